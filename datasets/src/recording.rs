//! The rows of one ETH-UCY-style recording (`frame ped x y`), shared by the parser
//! (`text_rows`) and the windowing (`eth_ucy`) without either importing the other.

use std::path::PathBuf;

/// One annotation row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// Frame id.
    pub frame: i64,
    /// Pedestrian id (local to the file).
    pub id: i64,
    /// x in metres.
    pub x: f32,
    /// y in metres.
    pub y: f32,
}

/// A parsed recording file.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The file it was read from.
    pub path: PathBuf,
    /// Rows in file order.
    pub rows: Vec<Row>,
}

impl Recording {
    /// File stem, used as `SceneMeta::source`.
    pub fn stem(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}
