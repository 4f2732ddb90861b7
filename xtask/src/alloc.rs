//! The process allocator: mimalloc, told to keep the memory it frees for reuse.
//!
//! A training step allocates and frees tensors of tens of MB each. glibc hands blocks that large
//! straight back to the kernel, which then zeroes fresh pages for them on the next step: on the
//! 128-window Graph-TERN bench that was ~2 M page faults per 32 windows and a third of the
//! process's CPU time in the kernel. With mimalloc keeping freed memory (no purging) the same
//! step ran 1.4–1.6× faster for ~25 % more peak memory (README, "Measured here").
//! `MIMALLOC_PURGE_DELAY` in the environment (milliseconds; mimalloc v3's default is 1000) overrides.

use std::ffi::c_int;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `mi_option_purge_delay` in mimalloc v3's `mi_option_e` (libmimalloc-sys 0.1.49 builds v3).
const PURGE_DELAY: c_int = 15;
/// mimalloc v3's default purge delay (ms): a different value means the index is not that option.
const DEFAULT_PURGE_DELAY_MS: std::ffi::c_long = 1000;

/// Never return freed memory to the OS, unless `MIMALLOC_PURGE_DELAY` says otherwise.
pub fn keep_freed_memory() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
        return;
    }
    // SAFETY: plain option reads and writes of the global allocator, at the start of `main`
    // (mimalloc's option setters are not thread-safe; no other thread exists yet).
    unsafe {
        if libmimalloc_sys::mi_option_get(PURGE_DELAY) == DEFAULT_PURGE_DELAY_MS {
            libmimalloc_sys::mi_option_set(PURGE_DELAY, -1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_purge_delay_index_is_mimallocs_and_is_switched_off() {
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
            eprintln!("MIMALLOC_PURGE_DELAY is set: the default is not ours to test");
            return;
        }
        // SAFETY: option reads; the test binary's other tests do not touch mimalloc options.
        let before = unsafe { libmimalloc_sys::mi_option_get(PURGE_DELAY) };
        assert!(
            before == DEFAULT_PURGE_DELAY_MS || before == -1,
            "option {PURGE_DELAY} is {before}: not mimalloc's purge delay"
        );
        keep_freed_memory();
        assert_eq!(unsafe { libmimalloc_sys::mi_option_get(PURGE_DELAY) }, -1);
    }
}
