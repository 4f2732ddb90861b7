//! Mutated inputs for the "parsers under fire" property tests: truncations, byte flips, huge
//! numbers, NaN/inf, lines deleted/duplicated/swapped, separators and garbage inserted, and, for
//! npy files, wrong headers (shape, dtype, order, length) and bad values in the body.
//!
//! Deterministic: case `i` of a test draws from `SplitMix64(mix(seed, i))`, so a failing case is
//! rerun alone with `SSWNP_FUZZ_CASE=i`. `SSWNP_FUZZ_CASES` sets the number of cases per adapter
//! (default [`DEFAULT_CASES`]; the full run is 100000).
#![allow(dead_code)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

/// Cases per adapter when `SSWNP_FUZZ_CASES` is unset (what CI runs).
pub const DEFAULT_CASES: usize = 2000;

/// Cases to run: `SSWNP_FUZZ_CASES`, else [`DEFAULT_CASES`]; with `SSWNP_FUZZ_CASE=i` only
/// case `i`.
pub fn case_range() -> std::ops::Range<usize> {
    if let Some(i) = std::env::var("SSWNP_FUZZ_CASE")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        return i..i + 1;
    }
    let n = std::env::var("SSWNP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .unwrap_or(DEFAULT_CASES);
    0..n
}

/// SplitMix64.
pub struct Rng(u64);

impl Rng {
    /// The stream of case `case` of test `seed`.
    pub fn for_case(seed: u64, case: usize) -> Self {
        let mut r = Rng(seed ^ 0x9e37_79b9_7f4a_7c15);
        r.next();
        Rng(r.next() ^ (case as u64).wrapping_mul(0xd1b5_4a32_d192_ed03))
    }
    /// Next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next() as u128 * n as u128) >> 64) as usize
    }
    /// One of `items`.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Numbers and near-numbers that parsers get wrong.
pub const NASTY_NUMBERS: &[&str] = &[
    "NaN",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "Infinity",
    "1e309",
    "-1e309",
    "1e39",
    "3.5e38",
    "1e-320",
    "18446744073709551616",
    "-9223372036854775809",
    "9223372036854775807",
    "9007199254740993",
    "99999999999999999999999999999999",
    "0",
    "-0",
    "",
    "1.0.0",
    "0x1F",
    "1,5",
    " 1",
    "+",
    "-",
    "e5",
    "1e",
    ".",
    "\u{663}",
    "1_000",
];

/// JSON-ish replacements for a token.
pub const NASTY_VALUES: &[&str] = &[
    "null",
    "true",
    "\"7\"",
    "[]",
    "{}",
    "[1,2]",
    "{\"x\":1}",
    "\"\"",
    "-",
    "1e999",
    "NaN",
];

fn is_num_byte(b: u8) -> bool {
    b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E')
}

/// The byte range of the numeric token at or after `from`, if any.
fn number_at(text: &[u8], from: usize) -> Option<(usize, usize)> {
    let start = (from..text.len()).find(|&i| text[i].is_ascii_digit())?;
    let mut s = start;
    while s > 0 && is_num_byte(text[s - 1]) {
        s -= 1;
    }
    let mut e = start;
    while e < text.len() && is_num_byte(text[e]) {
        e += 1;
    }
    Some((s, e))
}

fn line_starts(text: &[u8]) -> Vec<usize> {
    let mut v = vec![0];
    v.extend(
        text.iter()
            .enumerate()
            .filter(|(_, b)| **b == b'\n')
            .map(|(i, _)| i + 1)
            .filter(|&i| i < text.len()),
    );
    v
}

fn line_range(text: &[u8], starts: &[usize], l: usize) -> (usize, usize) {
    let s = starts[l];
    let e = starts.get(l + 1).copied().unwrap_or(text.len());
    (s, e)
}

/// One to three mutations of a text file; `separator` is the format's field separator.
/// Returns the bytes and a description of what was done.
pub fn mutate_text(base: &[u8], separator: u8, rng: &mut Rng) -> (Vec<u8>, String) {
    let mut t = base.to_vec();
    let mut what = Vec::new();
    for _ in 0..1 + rng.below(3) {
        if t.is_empty() {
            break;
        }
        let at = rng.below(t.len());
        match rng.below(12) {
            0 => {
                t.truncate(at);
                what.push(format!("truncate at {at}"));
            }
            1 => {
                let bit = 1u8 << rng.below(8);
                t[at] ^= bit;
                what.push(format!("flip bit {bit:#x} at {at}"));
            }
            2 => {
                let b = rng.next() as u8;
                t[at] = b;
                what.push(format!("byte {b:#x} at {at}"));
            }
            3..=5 => {
                if let Some((s, e)) = number_at(&t, at) {
                    let n = *rng.pick(NASTY_NUMBERS);
                    t.splice(s..e, n.bytes());
                    what.push(format!("number at {s} -> {n:?}"));
                }
            }
            6 => {
                if let Some((s, e)) = number_at(&t, at) {
                    let v = *rng.pick(NASTY_VALUES);
                    t.splice(s..e, v.bytes());
                    what.push(format!("token at {s} -> {v:?}"));
                }
            }
            7 => {
                let starts = line_starts(&t);
                let l = rng.below(starts.len());
                let (s, e) = line_range(&t, &starts, l);
                t.drain(s..e);
                what.push(format!("delete line {}", l + 1));
            }
            8 => {
                let starts = line_starts(&t);
                let l = rng.below(starts.len());
                let (s, e) = line_range(&t, &starts, l);
                let line = t[s..e].to_vec();
                let to = starts[rng.below(starts.len())];
                t.splice(to..to, line);
                what.push(format!("duplicate line {}", l + 1));
            }
            9 => {
                let starts = line_starts(&t);
                let (a, b) = (rng.below(starts.len()), rng.below(starts.len()));
                let (a, b) = (a.min(b), a.max(b));
                if a != b {
                    let (s1, e1) = line_range(&t, &starts, a);
                    let (s2, e2) = line_range(&t, &starts, b);
                    let (la, lb) = (t[s1..e1].to_vec(), t[s2..e2].to_vec());
                    let mut out = t[..s1].to_vec();
                    out.extend(&lb);
                    out.extend(&t[e1..s2]);
                    out.extend(&la);
                    out.extend(&t[e2..]);
                    t = out;
                    what.push(format!("swap lines {} and {}", a + 1, b + 1));
                }
            }
            10 => {
                let ins: &[u8] = match rng.below(4) {
                    0 => &[separator],
                    1 => b"\r",
                    2 => b"\n",
                    _ => b"",
                };
                if ins.is_empty() {
                    // Delete one separator (merges two fields).
                    if let Some(i) = (at..t.len()).find(|&i| t[i] == separator) {
                        t.remove(i);
                        what.push(format!("delete separator at {i}"));
                    }
                } else {
                    t.splice(at..at, ins.iter().copied());
                    what.push(format!("insert {ins:?} at {at}"));
                }
            }
            _ => {
                const GARBAGE: [&[u8]; 8] = [
                    b"\xff\xfe",
                    b"\x00",
                    b"\xc3",
                    b"\xe2\x82",
                    b"{{{{",
                    b"}}",
                    b"\"",
                    b"\\",
                ];
                let garbage = GARBAGE[rng.below(GARBAGE.len())];
                t.splice(at..at, garbage.iter().copied());
                what.push(format!("insert garbage {garbage:?} at {at}"));
            }
        }
    }
    (t, what.join(", "))
}

/// The first `n` lines of `text` (with their newlines).
pub fn first_lines(text: &[u8], n: usize) -> Vec<u8> {
    let starts = line_starts(text);
    match starts.get(n) {
        Some(&end) => text[..end].to_vec(),
        None => text.to_vec(),
    }
}

/// Runs `case` for every case index, catching panics; fails listing up to 10 bad cases (each
/// with its index and the mutation `case` wrote into its `&mut String`) when a case panics or
/// returns `Err`. Prints the count and the time (visible with `--nocapture`).
pub fn run_cases(
    name: &str,
    seed: u64,
    mut case: impl FnMut(&mut Rng, &mut String) -> Result<(), String>,
) {
    let range = case_range();
    let started = Instant::now();
    let mut failures = Vec::new();
    let (mut n, mut panics) = (0usize, 0usize);
    for i in range.clone() {
        let mut rng = Rng::for_case(seed, i);
        let mut what = String::new();
        n += 1;
        let r = catch_unwind(AssertUnwindSafe(|| case(&mut rng, &mut what)));
        match r {
            Ok(Ok(())) => {}
            Ok(Err(msg)) => failures.push(format!("case {i} [{what}]: {msg}")),
            Err(p) => {
                panics += 1;
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                failures.push(format!("case {i} [{what}]: PANIC {msg}"));
            }
        }
    }
    eprintln!(
        "{name}: {n} mutated inputs in {:.2}s, {} failures ({panics} panics)",
        started.elapsed().as_secs_f64(),
        failures.len()
    );
    if !failures.is_empty() {
        let shown: Vec<&String> = failures.iter().take(10).collect();
        panic!(
            "{name}: {} of {n} cases failed (rerun one with SSWNP_FUZZ_CASE=i):\n{}",
            failures.len(),
            shown
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("\n")
        );
    }
}
