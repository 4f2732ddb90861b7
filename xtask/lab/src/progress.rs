//! Progress bars on stderr for the library's long tasks (downloads).

use std::sync::Arc;

use indicatif::{ProgressBar, ProgressStyle};
use sswnp_datasets::fetch::{Progress, ProgressTask};

struct Bars;

struct Bar(ProgressBar);

impl ProgressTask for Bar {
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl Progress for Bars {
    fn start(&self, what: &str, total: Option<u64>, bytes: bool) -> Box<dyn ProgressTask> {
        let pb = match total {
            Some(l) => ProgressBar::new(l),
            None => ProgressBar::new_spinner(),
        };
        let tpl = match (total.is_some(), bytes) {
            (true, true) => "{msg} [{bar:30}] {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
            (true, false) => "{msg} [{bar:30}] {pos}/{len} files",
            (false, _) => "{msg} {spinner} {bytes} {bytes_per_sec}",
        };
        if let Ok(style) = ProgressStyle::with_template(tpl) {
            pb.set_style(style.progress_chars("=> "));
        }
        pb.set_message(what.to_string());
        Box::new(Bar(pb))
    }
    fn notice(&self, text: &str) {
        eprintln!("{text}");
    }
}

/// indicatif bars on stderr (hidden when stderr is not a terminal, as indicatif does).
pub fn bars() -> Arc<dyn Progress> {
    Arc::new(Bars)
}
