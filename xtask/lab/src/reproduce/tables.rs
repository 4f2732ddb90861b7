//! The main table of a target and its sections (clean vs noisy test, validation curves,
//! schedule estimates), rebuilt from every finished run.

use super::*;

pub(super) fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, if v.len() > 1 { var.sqrt() } else { 0.0 })
}

/// `mean ± std` (the mean alone for one value), signed for differences.
pub(super) fn fmt_mean_std(v: &[f64], signed: bool) -> String {
    if v.is_empty() {
        return "–".into();
    }
    let (m, s) = mean_std(v);
    let m = if signed {
        format!("{m:+.3}")
    } else {
        format!("{m:.3}")
    };
    if v.len() > 1 {
        format!("{m} ± {s:.3}")
    } else {
        m
    }
}

pub(super) fn fmt_ms(v: &[f64]) -> String {
    fmt_mean_std(v, false)
}

/// One table cell: the numbers of the runs that did not diverge, and the runs that did.
#[derive(Default)]
pub(super) struct Cell {
    pub(super) ade: Vec<f64>,
    pub(super) fde: Vec<f64>,
    pub(super) seeds: Vec<u64>,
    pub(super) best_epochs: Vec<usize>,
    pub(super) last_epochs: Vec<usize>,
    pub(super) skipped_steps: usize,
    pub(super) diverged: Vec<String>,
    pub(super) epoch_s: Vec<f64>,
    pub(super) wall_s: f64,
}

impl Cell {
    fn from(runs: &[Finished], selection: Option<Selection>) -> Self {
        let mut c = Cell::default();
        for f in runs {
            c.wall_s += f.summary.wall_s;
            if let Some(d) = &f.summary.diverged {
                c.diverged.push(format!(
                    "seed {}: {} non-finite at epoch {} step {}",
                    f.seed,
                    d.what(),
                    d.epoch,
                    d.step
                ));
                continue;
            }
            let (Some(fit), Some(test), Some(best)) = (
                &f.summary.fit,
                f.summary.test_under(selection),
                f.summary.best_epoch_under(selection),
            ) else {
                continue;
            };
            c.ade.push(test.min_ade);
            c.fde.push(test.min_fde);
            c.seeds.push(f.seed);
            c.best_epochs.push(best);
            c.last_epochs.push(fit.last_epoch);
            c.skipped_steps += fit.skipped_steps;
            if f.summary.epoch_s > 0.0 {
                c.epoch_s.push(f.summary.epoch_s);
            }
        }
        c
    }

    /// `ADE / FDE`, marked when a run of the cell diverged or skipped steps.
    fn text(&self) -> String {
        let mut s = if self.ade.is_empty() {
            "–".to_string()
        } else {
            format!("{} / {}", fmt_ms(&self.ade), fmt_ms(&self.fde))
        };
        if !self.diverged.is_empty() {
            s += &format!(" **†{} diverged**", self.diverged.len());
        }
        if self.skipped_steps > 0 {
            s += &format!(" ‡{} steps skipped", self.skipped_steps);
        }
        s
    }
}

/// Per-seed differences `S − B` over the seeds both variants finished.
pub(super) fn paired(b: &Cell, s: &Cell) -> (Vec<f64>, Vec<f64>) {
    let mut da = Vec::new();
    let mut df = Vec::new();
    for (i, seed) in s.seeds.iter().enumerate() {
        if let Some(j) = b.seeds.iter().position(|x| x == seed) {
            da.push(s.ade[i] - b.ade[j]);
            df.push(s.fde[i] - b.fde[j]);
        }
    }
    (da, df)
}

pub(super) fn fmt_diff(v: &[f64]) -> String {
    fmt_mean_std(v, true)
}

pub(super) fn pct(ours: &[f64], reference: &[f64]) -> String {
    if ours.is_empty() || reference.is_empty() {
        return "–".into();
    }
    format!(
        "{:+.1}%",
        paper::rel_pct(mean_std(ours).0, mean_std(reference).0)
    )
}

pub(super) fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

pub(super) fn write_tables<R: Registry>(a: &Args<R>, model: &str, wall: f64) -> Result<()> {
    let t = a.target;
    let out = if a.profile.quick {
        a.out_dir.join(t.results).join("quick")
    } else {
        a.out_dir.join(t.results)
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let sample = experiment::<R>(t, model, t.splits[0], "B", 0, &a.profile)?;
    let training = sample.training();
    let data_line = match &sample.data {
        DataSpec::Nba(n) => Some(n.describe(&a.data_dir).to_string()),
        DataSpec::Trajnet(t) => Some(t.describe()),
        _ => None,
    };
    // (runs, seconds) of every finished run of the table, whenever it was trained; the seconds are
    // those of each run's last process (`wall_s`), not of the processes it resumed from.
    let runs_wall = t
        .splits
        .iter()
        .flat_map(|split| variants(t).into_iter().map(move |v| (split, v)))
        .flat_map(|(split, v)| finished(a, model, split, v.name))
        .fold((0usize, 0f64), |(n, w), f| (n + 1, w + f.summary.wall_s));
    let mut md = String::new();
    writeln!(md, "# {model} on {}: baseline (B) vs B+SSWNP", t.dataset)?;
    writeln!(md)?;
    writeln!(
        md,
        "- profile: **{}**{}",
        a.profile.tag(),
        if a.profile.quick {
            " (capped windows, 1 epoch: a smoke test, NOT comparable with the paper)".to_string()
        } else if let Some(w) = a.profile.max_windows {
            format!(
                " (at most {}/{}/{} train/valid/test windows per split, evenly spaced: a learning run, NOT comparable with the paper)",
                w.train, w.valid, w.test
            )
        } else {
            String::new()
        }
    )?;
    if let Some(d) = data_line {
        writeln!(md, "- data: {d}")?;
    }
    writeln!(
        md,
        "- training: {} epochs max, gradient clipping: {}, early stopping: {}, non-finite steps: {:?}; the same for B and B+SSWNP",
        training.epochs,
        training
            .grad_clip_norm
            .map(|c| format!("norm {c}"))
            .unwrap_or_else(|| "none".into()),
        training
            .early_stopping_patience
            .map(|p| format!(
                "after {p} epochs without a {}",
                selection_words(training.selection, training.valid_k).replace("lowest", "lower")
            ))
            .unwrap_or_else(|| "none (the original's schedule)".into()),
        training.non_finite
    )?;
    writeln!(
        md,
        "- evaluation: the model's own protocol (see `{} eval`), selection: **{}**{}; device: {}",
        crate::cli::program(),
        selection_words(
            a.table_selection.unwrap_or(training.selection),
            training.valid_k
        ),
        if a.table_selection.is_some_and(|s| s != training.selection) {
            format!(
                " (the model each run kept under that rule; training stopped early on the {})",
                selection_words(training.selection, training.valid_k)
            )
        } else {
            String::new()
        },
        a.device_name
    )?;
    if let Some(cap) = a.profile.max_windows {
        match schedule_estimate(a, model, cap) {
            Ok(line) => writeln!(md, "- {line}")?,
            Err(e) => eprintln!("[{}/{model}] no schedule estimate: {e:#}", t.name),
        }
    }
    writeln!(
        md,
        "- written at commit {} by `{} reproduce {}{}{}{}{} --models {model}` (the processes that finished the {} runs below: {:.0} s of training and test evaluation in all; a resumed run counts only its last process, its s/epoch every epoch; this invocation: {wall:.0} s); every run directory is under `{}`",
        commit(),
        crate::cli::program(),
        t.name,
        profile_flags(&a.profile),
        // The table holds every finished run of its splits; the flag names what this
        // invocation trained.
        if a.splits.len() == t.splits.len() {
            String::new()
        } else {
            format!(" --splits {}", a.splits.join(","))
        },
        match a.seeds.as_slice() {
            [0] => String::new(),
            s => format!(" --seeds {}", s.len()),
        },
        if a.variants.len() == variants(t).len() {
            String::new()
        } else {
            format!(" --variants {}", a.variants.join(","))
        },
        runs_wall.0,
        runs_wall.1,
        a.runs_dir
            .join(t.name)
            .join(a.profile.tag())
            .join(model)
            .display()
    )?;
    writeln!(
        md,
        "- paper: `shared/design/paper-tables.md` (the SSWNP paper); RD = relative difference of B+SSWNP against B (negative: SSWNP lower = better)"
    )?;
    for (_, note) in t.notes.iter().filter(|(m, _)| *m == model) {
        writeln!(md, "- {note}")?;
    }
    writeln!(
        md,
        "- cells: mean ± std over seeds; paired S − B: per-seed differences, mean ± std; Col-I / Col-II: TrajNet++ collision rates of the first of K i.i.d. decoder samples on the test part (`eval --protocol decode`; 0.1 m radius; every evaluated agent as primary where the data names none), mean over seeds; † a run diverged (its numbers are left out, see the list below); ‡ steps skipped on non-finite values"
    )?;
    writeln!(md)?;
    let paper_label = match t.paper_reference {
        Some(r) => format!("paper {r} "),
        None => "paper ".to_string(),
    };
    writeln!(
        md,
        "| split | ω/λ | seeds | {paper_label}B | {paper_label}B+SSWNP | {paper_label}RD ADE/FDE | our B | our B+SSWNP | our RD ADE/FDE | paired S − B ADE | paired S − B FDE | Col-I / Col-II % B | Col-I / Col-II % S | best epochs B / S | epochs run B / S | s/epoch B / S |"
    )?;
    writeln!(md, "|{}", "---|".repeat(16))?;
    let mut csv = String::from(
        "target,model,split,omega,lambda,profile,max_epochs,seeds_b,seeds_s,paper_b_ade,paper_b_fde,paper_s_ade,paper_s_fde,b_ade,b_ade_std,b_fde,b_fde_std,s_ade,s_ade_std,s_fde,s_fde_std,paired_ade,paired_ade_std,paired_fde,paired_fde_std,b_col1,b_col2,s_col1,s_col2,b_best_epochs,s_best_epochs,b_last_epochs,s_last_epochs,b_diverged,s_diverged,b_skipped_steps,s_skipped_steps,b_epoch_s,s_epoch_s,paper_model,paper_source\n",
    );
    let mut notes = Vec::new();
    for split in t.splits {
        let b = Cell::from(&finished(a, model, split, "B"), a.table_selection);
        let s = Cell::from(&finished(a, model, split, "B+SSWNP"), a.table_selection);
        if b.seeds.is_empty()
            && s.seeds.is_empty()
            && b.diverged.is_empty()
            && s.diverged.is_empty()
        {
            continue;
        }
        for d in b.diverged.iter().map(|d| format!("{split} B {d}")) {
            notes.push(d);
        }
        for d in s.diverged.iter().map(|d| format!("{split} B+SSWNP {d}")) {
            notes.push(d);
        }
        let ol = paper::omega_lambda(t.dataset, split);
        let p = (t.paper)(model, split);
        let (da, df) = paired(&b, &s);
        let join = |v: &[usize]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        // A variant with no finished run reads "–" in the table, as its other cells do.
        let epochs_md = |v: &[usize]| {
            if v.is_empty() {
                "–".to_string()
            } else {
                join(v)
            }
        };
        let ep = |c: &Cell| {
            if c.epoch_s.is_empty() {
                "–".to_string()
            } else {
                format!("{:.1}", mean_std(&c.epoch_s).0)
            }
        };
        let (bc, bc_csv) = collision_text(a, model, split, B.name)?;
        let (sc, sc_csv) = collision_text(a, model, split, SSWNP.name)?;
        let csv_col = |c: String| if c.is_empty() { ",".to_string() } else { c };
        writeln!(
            md,
            "| {split} | {} | {} / {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {bc} | {sc} | {} / {} | {} / {} | {} / {} |",
            ol.map(|o| format!("{}/{}", o.omega, o.lambda))
                .unwrap_or_default(),
            b.seeds.len(),
            s.seeds.len(),
            p.map(|p| format!("{} / {}", p.baseline.ade, p.baseline.fde))
                .unwrap_or("–".into()),
            p.map(|p| format!("{} / {}", p.sswnp.ade, p.sswnp.fde))
                .unwrap_or("–".into()),
            p.map(|p| format!(
                "{:+.1}% / {:+.1}%",
                paper::rel_pct(p.sswnp.ade, p.baseline.ade),
                paper::rel_pct(p.sswnp.fde, p.baseline.fde)
            ))
            .unwrap_or("–".into()),
            b.text(),
            s.text(),
            pct(&s.ade, &b.ade),
            pct(&s.fde, &b.fde),
            fmt_diff(&da),
            fmt_diff(&df),
            epochs_md(&b.best_epochs),
            epochs_md(&s.best_epochs),
            epochs_md(&b.last_epochs),
            epochs_md(&s.last_epochs),
            ep(&b),
            ep(&s),
        )?;
        let o = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        let ms = |v: &[f64]| {
            if v.is_empty() {
                (String::new(), String::new())
            } else {
                let (m, s) = mean_std(v);
                (format!("{m:.4}"), format!("{s:.4}"))
            }
        };
        let (ba, bas) = ms(&b.ade);
        let (bf, bfs) = ms(&b.fde);
        let (sa, sas) = ms(&s.ade);
        let (sf, sfs) = ms(&s.fde);
        let (pa, pas) = ms(&da);
        let (pf, pfs) = ms(&df);
        writeln!(
            csv,
            "{},{model},{split},{},{},{},{},{},{},{},{},{},{},{ba},{bas},{bf},{bfs},{sa},{sas},{sf},{sfs},{pa},{pas},{pf},{pfs},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            t.name,
            o(ol.map(|o| o.omega)),
            o(ol.map(|o| o.lambda)),
            a.profile.tag(),
            training.epochs,
            b.seeds.len(),
            s.seeds.len(),
            o(p.map(|p| p.baseline.ade)),
            o(p.map(|p| p.baseline.fde)),
            o(p.map(|p| p.sswnp.ade)),
            o(p.map(|p| p.sswnp.fde)),
            csv_col(bc_csv),
            csv_col(sc_csv),
            join(&b.best_epochs).replace(',', ";"),
            join(&s.best_epochs).replace(',', ";"),
            join(&b.last_epochs).replace(',', ";"),
            join(&s.last_epochs).replace(',', ";"),
            b.diverged.len(),
            s.diverged.len(),
            b.skipped_steps,
            s.skipped_steps,
            ms(&b.epoch_s).0,
            ms(&s.epoch_s).0,
            match (p, t.paper_reference) {
                (None, _) => String::new(),
                (Some(_), Some(r)) => r.to_string(),
                (Some(_), None) => model.to_string(),
            },
            match (p, t.paper_reference) {
                (None, _) => "none: not a model or split of the paper".to_string(),
                (Some(_), Some(r)) => format!(
                    "shared/design/paper-tables.md: {r}'s row; {model} is not a paper model (reference only)"
                ),
                (Some(_), None) => "shared/design/paper-tables.md".to_string(),
            },
        )?;
        if let Err(e) = plot_valid_curves(a, model, split, &out) {
            eprintln!(
                "[{}/{model}/{split}] no validation-curve plot: {e:#}",
                t.name
            );
        }
    }
    if !notes.is_empty() {
        writeln!(md)?;
        writeln!(md, "Diverged runs (stopped on the first non-finite value):")?;
        for n in notes {
            writeln!(md, "- {n}")?;
        }
    }
    match t.extra_tables {
        Some(ExtraTables::Nba) => nba_tables(a, model, &mut md)?,
        Some(ExtraTables::Trajnet) => trajnet_tables(a, model, &mut md)?,
        Some(ExtraTables::Study) => study_tables(a, model, &mut md)?,
        None => {}
    }
    noisy_environment_section(a, model, &out, &mut md)?;
    // One file per profile: a table of one recipe never replaces another's.
    let stem = match a.profile.tag().as_str() {
        "full" | "quick" => model.to_string(),
        tag => format!("{model}-{tag}"),
    };
    let mut md_path = out.join(format!("{stem}.md"));
    // A table is rebuilt from the runs on this machine: one that cites fewer runs than the
    // table already there (a new user's two splits against a committed five) must not replace
    // it. It goes beside its runs instead.
    if let Some(old) = std::fs::read_to_string(&md_path)
        .ok()
        .and_then(|t| cited_runs(&t))
        .filter(|old| *old > runs_wall.0)
    {
        let beside = a.runs_dir.join(t.name).join(a.profile.tag());
        std::fs::create_dir_all(&beside)
            .with_context(|| format!("creating {}", beside.display()))?;
        println!(
            "{} cites {old} finished runs and this table {}: it is kept as it is, and this table goes beside the runs",
            md_path.display(),
            runs_wall.0
        );
        md_path = beside.join(format!("{stem}.md"));
    }
    let csv_path = md_path.with_extension("csv");
    // Beside and renamed, so a crash never truncates an earlier complete table.
    for (path, text) in [(&md_path, &md), (&csv_path, &csv)] {
        let tmp = path.with_extension("partial");
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("{md}");
    println!("wrote {} and {}", md_path.display(), csv_path.display());
    Ok(())
}

/// How many finished runs a written table says it holds (its header's "… N runs below").
pub(super) fn cited_runs(table: &str) -> Option<usize> {
    let head = &table[..table.find(" runs below")?];
    head.rsplit(' ').next()?.parse().ok()
}

/// The original schedule's cost on this device, extrapolated from a window-capped learning run:
/// its mean epoch time per training window, times the full training part's windows and the
/// original's epoch count. Epoch time here includes the validation pass, which shrinks with the
/// cap too, so the per-window scaling holds for both.
pub(super) fn schedule_estimate<R: Registry>(
    a: &Args<R>,
    model: &str,
    cap: WindowCap,
) -> Result<String> {
    let t = a.target;
    let split = t.splits[0];
    let full = experiment::<R>(t, model, split, B.name, 0, &Profile::default())?;
    let epochs = full.training().epochs;
    let windows = crate::datasource::load(&full.data, &a.data_dir)?
        .train
        .len();
    let per_variant = |v: &str| -> Option<f64> {
        let runs = finished(a, model, split, v);
        let s: Vec<f64> = runs
            .iter()
            .map(|f| f.summary.epoch_s)
            .filter(|s| *s > 0.0)
            .collect();
        (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64)
    };
    let scale = windows as f64 / cap.train.min(windows).max(1) as f64;
    let parts: Vec<String> = [B.name, SSWNP.name]
        .into_iter()
        .filter_map(|v| {
            let full = per_variant(v)? * scale;
            Some(format!(
                "{v}: one epoch ≈ {:.1} min, {epochs} epochs ≈ {:.1} h",
                full / 60.0,
                full * epochs as f64 / 3600.0
            ))
        })
        .collect();
    if parts.is_empty() {
        bail!("no finished run yet");
    }
    Ok(format!(
        "estimate of the original schedule on this device ({}), over all {windows} training windows of {split}: {} (these runs' mean s/epoch × {scale:.1}, the full training part over the cap; the epoch times are as measured, under whatever else shared the machine; no GPU measured here)",
        a.device_name,
        parts.join("; ")
    ))
}

pub(super) fn profile_flags(p: &Profile) -> String {
    let mut s = String::new();
    if p.quick {
        s += " --quick";
    }
    if let Some(w) = p.max_windows {
        s += &format!(" --max-windows {},{},{}", w.train, w.valid, w.test);
    }
    if let Some(e) = p.epochs {
        s += &format!(" --epochs {e}");
    }
    if let Some(pt) = p.patience {
        s += &format!(" --patience {pt}");
    }
    if p.skip_non_finite {
        s += " --skip-non-finite";
    }
    if let Some(c) = p.grad_clip_norm {
        s += &format!(" --grad-clip-norm {c}");
    }
    if let Some(n) = p.passes {
        s += &format!(" --passes {n}");
    }
    if p.concurrent_halves {
        s += " --concurrent-halves";
    }
    if let Some(r) = p.repeats {
        s += &format!(" --repeats {r}");
    }
    if let Some(sel) = p.selection {
        s += &format!(" --selection {}", sel.label());
    }
    s
}

/// What a selection rule keeps, in words.
pub(super) fn selection_words(sel: Selection, k: usize) -> String {
    match sel {
        Selection::ValidLoss => "lowest validation loss".into(),
        Selection::ValidMinAde => format!("lowest validation minADE@{k}"),
    }
}

/// Every validation curve of both variants, every seed, on one split: the loss in
/// `{model}-{profile}-{split}-valid.png`, each other metric the model logs (e.g. minADE@6) in
/// `{model}-{profile}-{split}-valid-{metric}.png`.
pub(super) fn plot_valid_curves<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    out: &Path,
) -> Result<()> {
    let dir = split_dir(a, model, split);
    let mut runs = Vec::new();
    for (i, variant) in [B.name, SSWNP.name].iter().enumerate() {
        for f in finished(a, model, split, variant) {
            let run = dir.join(format!("{variant}-seed{}", f.seed));
            let curves: Vec<_> = sswnp::train::read_curves(&run)
                .into_iter()
                .filter(|c| c.split == "valid")
                .collect();
            runs.push((i, format!("{variant} seed {}", f.seed), curves));
        }
    }
    let mut metrics: Vec<String> = runs
        .iter()
        .flat_map(|(_, _, curves)| curves.iter().map(|c| c.metric.clone()))
        .collect();
    metrics.sort();
    metrics.dedup();
    for metric in metrics {
        let series: Vec<_> = runs
            .iter()
            .filter_map(|(i, label, curves)| {
                let c = curves.iter().find(|c| c.metric == metric)?;
                Some(crate::plot::Series {
                    label: label.clone(),
                    color: *i,
                    points: c.points.iter().map(|p| (p.epoch as f64, p.value)).collect(),
                })
            })
            .collect();
        let (file, title, y) = if metric == "Loss" {
            (
                format!("{model}-{}-{split}-valid.png", a.profile.tag()),
                "validation loss".to_string(),
                "validation L_tp".to_string(),
            )
        } else {
            let safe: String = metric
                .chars()
                .filter(|c| c.is_ascii_alphanumeric())
                .collect();
            (
                format!("{model}-{}-{split}-valid-{safe}.png", a.profile.tag()),
                format!("validation {metric}"),
                format!("validation {metric}"),
            )
        };
        crate::plot::lines(
            &out.join(file),
            &format!("{model} on {split}: {title} (B blue, B+SSWNP red)"),
            "epoch",
            &y,
            &series,
        )?;
    }
    Ok(())
}

/// The noisy test environment for the first seed's B and B+SSWNP of a split: minADE/minFDE at
/// test-noise levels 0, ω, 2ω (the split's training ω), 0.1, 0.2 and 0.5, as a table and a
/// curve in `results/<target>/robustness/`.
pub(super) fn robustness<R: Registry>(a: &Args<R>, model: &str, split: &str) -> Result<()> {
    let seed = a.seeds[0];
    let dir = |v: &str| run_dir(a, model, split, v, seed);
    let (b, s) = (dir("B"), dir("B+SSWNP"));
    let ok = |d: &Path| read_summary(d).is_some_and(|x| x.test.is_some());
    if !(ok(&b) && ok(&s)) {
        return Ok(());
    }
    let omega = paper::omega_lambda(a.target.dataset, split).map_or(0.1, |o| o.omega);
    let mut levels = vec![0.0, omega, 2.0 * omega, 0.1, 0.2, 0.5];
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let eval = |run: &Path| {
        crate::run::eval::<R>(
            &crate::run::EvalArgs {
                source: crate::run::EvalSource::Run(run.to_path_buf()),
                part: "test".into(),
                req: crate::registry::EvalRequest {
                    seed,
                    repeats: a.profile.quick.then_some(1),
                    ..Default::default()
                },
                test_noise: levels.clone(),
                save_predictions: None,
                data_dir: a.data_dir.clone(),
            },
            &a.device,
        )
    };
    let (rb, rs) = (eval(&b)?, eval(&s)?);
    let out = a.out_dir.join(a.target.results).join(if a.profile.quick {
        "quick/robustness"
    } else {
        "robustness"
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let stem = format!("{model}-{}-{split}", a.profile.tag());
    let names = ["B".to_string(), "B+SSWNP".to_string()];
    let table = crate::run::robustness_table(&names, &rb, &rs);
    std::fs::write(
        out.join(format!("{stem}.txt")),
        format!(
            "{model} on {split}, seed {seed}, profile {}: test-time noise std in data units (the split's training ω = {omega})\n{table}",
            a.profile.tag()
        ),
    )?;
    crate::run::robustness_plot(&out.join(format!("{stem}.png")), &names, &rb, &rs)?;
    println!("{table}");
    Ok(())
}

/// The noisy-environment tables `robustness` wrote for this model's splits, with the paper's
/// clean/noisy figures where it gives them (its test-noise scale is not stated).
pub(super) fn noisy_environment_section<R: Registry>(
    a: &Args<R>,
    model: &str,
    out: &Path,
    md: &mut String,
) -> Result<()> {
    let mut any = false;
    for split in a.target.splits {
        let path = out
            .join("robustness")
            .join(format!("{model}-{}-{split}.txt", a.profile.tag()));
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        if !any {
            writeln!(md)?;
            writeln!(
                md,
                "## Clean vs noisy test environment (first seed; test noise added to the observed past)"
            )?;
            if let Some((clean, noisy)) = paper::noisy_environment(model) {
                writeln!(md)?;
                writeln!(
                    md,
                    "Paper (test-noise scale not stated): clean B {} / {}, B+SSWNP {} / {}; noisy B {} / {}, B+SSWNP {} / {}.",
                    clean.baseline.ade,
                    clean.baseline.fde,
                    clean.sswnp.ade,
                    clean.sswnp.fde,
                    noisy.baseline.ade,
                    noisy.baseline.fde,
                    noisy.sswnp.ade,
                    noisy.sswnp.fde
                )?;
            }
            any = true;
        }
        writeln!(md)?;
        writeln!(md, "```text\n{}```", text)?;
    }
    Ok(())
}

/// An evaluation of a finished run kept in `file` beside its `best.bpk` (evaluated again when
/// older than it): `part` with `protocol` (`None`: the model's own).
pub(super) fn cached_eval<R: Registry>(
    a: &Args<R>,
    run: &Path,
    seed: u64,
    part: &str,
    protocol: Option<&str>,
    file: &str,
) -> Result<crate::report::EvalJson> {
    let req = crate::registry::EvalRequest {
        seed,
        protocol: protocol.map(str::to_string),
        ..Default::default()
    };
    let source = crate::run::EvalSource::Run(run.to_path_buf());
    cached_eval_of(
        a,
        source,
        &run.join("best.bpk"),
        part,
        req,
        0.0,
        &run.join(file),
    )
}

/// `source`'s evaluation kept in `file` (evaluated again when older than `weights`), at
/// `test_noise` (data units added to the observed past; 0: the clean environment).
pub(super) fn cached_eval_of<R: Registry>(
    a: &Args<R>,
    source: crate::run::EvalSource,
    weights: &Path,
    part: &str,
    req: crate::registry::EvalRequest,
    test_noise: f64,
    file: &Path,
) -> Result<crate::report::EvalJson> {
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let kept = || {
        std::fs::read_to_string(file)
            .map_err(anyhow::Error::from)
            .and_then(|t| Ok(serde_json::from_str(&t)?))
    };
    match (modified(file), modified(weights)) {
        (Some(f), Some(b)) if f >= b => {
            if let Ok(r) = kept() {
                return Ok(r);
            }
        }
        // A run carried without these weights (only its selected model is committed) keeps
        // the evaluations made where it was trained.
        (Some(_), None) => return kept(),
        _ => {}
    }
    let mut r = crate::run::eval::<R>(
        &crate::run::EvalArgs {
            source,
            part: part.into(),
            req,
            test_noise: vec![test_noise],
            save_predictions: None,
            data_dir: a.data_dir.clone(),
        },
        &a.device,
    )?;
    let r = r.pop().context("no evaluation result")?;
    let tmp = file.with_extension("partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&r)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, file).with_context(|| format!("writing {}", file.display()))?;
    Ok(r)
}

/// The model's own protocol on the validation part (`valid-eval.json`).
pub(super) fn valid_eval<R: Registry>(
    a: &Args<R>,
    run: &Path,
    seed: u64,
) -> Result<crate::report::EvalJson> {
    cached_eval(a, run, seed, "valid", None, "valid-eval.json")
}

/// Col-I / Col-II (%) of a run's test part from the `decode` protocol (`test-decode-eval.json`);
/// `None` where the scenes have no neighbours.
pub(super) fn test_collisions<R: Registry>(
    a: &Args<R>,
    run: &Path,
    seed: u64,
) -> Result<Option<(f64, f64)>> {
    let r = cached_eval(
        a,
        run,
        seed,
        "test",
        Some(crate::run::DECODE_PROTOCOL),
        "test-decode-eval.json",
    )?;
    Ok(r.collisions.map(|c| (c.col_i_percent, c.col_ii_percent)))
}

/// The run directories of one (model, split) of this profile.
pub(super) fn split_dir<R: Registry>(a: &Args<R>, model: &str, split: &str) -> PathBuf {
    a.runs_dir
        .join(a.target.name)
        .join(a.profile.tag())
        .join(model)
        .join(split)
}

/// `eval_run(run directory, seed)` over a variant's finished runs that did not diverge, the
/// pairs it returns collected.
pub(super) fn over_runs<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
    mut eval_run: impl FnMut(&Path, u64) -> Result<Option<(f64, f64)>>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let dir = split_dir(a, model, split);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for f in finished(a, model, split, variant)
        .iter()
        .filter(|f| f.summary.diverged.is_none())
    {
        if let Some((x, y)) = eval_run(&dir.join(format!("{variant}-seed{}", f.seed)), f.seed)? {
            xs.push(x);
            ys.push(y);
        }
    }
    Ok((xs, ys))
}

/// Mean Col-I / Col-II over a variant's finished runs (`–` without neighbours).
pub(super) fn collision_text<R: Registry>(
    a: &Args<R>,
    model: &str,
    split: &str,
    variant: &str,
) -> Result<(String, String)> {
    let (c1, c2) = over_runs(a, model, split, variant, |run, seed| {
        test_collisions(a, run, seed)
    })?;
    if c1.is_empty() {
        return Ok(("–".into(), String::new()));
    }
    let (m1, m2) = (mean_std(&c1).0, mean_std(&c2).0);
    Ok((format!("{m1:.2} / {m2:.2}"), format!("{m1:.4},{m2:.4}")))
}

/// `(ADE, FDE)` at the horizon labelled `label` of every finished run's test result.
pub(super) fn at_horizon(runs: &[Finished], label: &str) -> (Vec<f64>, Vec<f64>) {
    runs.iter()
        .filter(|f| f.summary.diverged.is_none())
        .filter_map(|f| f.summary.test.as_ref())
        .filter_map(|t| {
            t.horizons
                .iter()
                .find(|h| h.label.as_deref() == Some(label))
        })
        .map(|h| (h.min_ade, h.min_fde))
        .unzip()
}

pub(super) fn ade_fde(ade: &[f64], fde: &[f64]) -> String {
    if ade.is_empty() {
        "–".into()
    } else {
        format!("{} / {}", fmt_ms(ade), fmt_ms(fde))
    }
}
