//! The on-disk layout of a shard: one `.npy` file per field, each with a fixed 128-byte
//! header (so the header can be written before the row count is known and rewritten in
//! place) followed by the rows, little-endian, C order.
//!
//! | file | dtype | row shape | content |
//! |---|---|---|---|
//! | `ids.npy` | `<u8` | `()` | mechanism id (generation index, or source row for imports); the split hashes it |
//! | `joints.npy` | `\|u1` | `()` | joint count `n` |
//! | `ground.npy` | `\|u1` | `(20,)` | 1 = ground; padding joints are ground (LINKS layout) |
//! | `adjacency.npy` | `<u4` | `(20,)` | row `i`: bit `j` set when a link joins joints `i` and `j` |
//! | `positions.npy` | `<f4` | `(20, 2)` | joint positions at crank angle 0 (padding 0) |
//! | `curves.npy` | `<f4` | `(200, 2)` | target path, 200 arc-length-equidistant points, centred, unit RMS radius |
//! | `frames.npy` | `<f8` | `(3,)` | `(cx, cy, scale)`: path = `(cx, cy) + scale * curve` |
//!
//! That is the **full** layout ([`Layout::Full`], format version 1, 1,893 bytes per
//! mechanism). The **compact** layout ([`Layout::Compact`], format version 2, 501 bytes)
//! stores, instead of `curves.npy`:
//!
//! | file | dtype | row shape | content |
//! |---|---|---|---|
//! | `scan.npy` | `<f2` | `(50, 2)` | every 4th point of the 200-point curve (the exact retriever's scan resolution), half precision |
//! | `hashes.npy` | `<u8` | `()` | the near-duplicate hash of the 200-point curve (resume and merge need it) |
//!
//! and recomputes the 200-point curve on demand from the stored row: the generator's own
//! steps (the mechanism from its `f32` positions, the 2000-step simulation, the resampling),
//! so it is bit for bit the curve the full layout stores.
//!
//! numpy reads every file with `np.load(path, mmap_mode="r")`.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// Size of every shard file's `.npy` header, in bytes (a multiple of 64, as numpy likes).
pub const HEADER_BYTES: usize = 128;
/// Joints per mechanism row (padding included).
pub const MAX_JOINTS: usize = linksmith_mech::MAX_JOINTS;
/// Points per stored target curve.
pub const CURVE_POINTS: usize = 200;
/// Points per scan curve of the compact layout (every [`SCAN_STRIDE`]-th curve point).
pub const SCAN_POINTS: usize = 50;
/// Curve points per scan point.
pub const SCAN_STRIDE: usize = CURVE_POINTS / SCAN_POINTS;

/// How an atlas stores its curves.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// The 200-point curve in `f32` (`curves.npy`): zero-copy curves, 1,893 bytes per
    /// mechanism. Format version 1.
    Full,
    /// A 50-point `f16` scan curve and the duplicate hash; the 200-point curve is
    /// recomputed on demand. 501 bytes per mechanism. Format version 2. The default for
    /// new atlases.
    #[default]
    Compact,
}

impl Layout {
    /// Both layouts.
    pub const ALL: [Layout; 2] = [Layout::Full, Layout::Compact];

    /// The layout of manifests written before layouts existed.
    pub fn legacy() -> Layout {
        Layout::Full
    }

    /// Its name (`full` or `compact`).
    pub fn name(self) -> &'static str {
        match self {
            Layout::Full => "full",
            Layout::Compact => "compact",
        }
    }

    /// The manifest's `format_version` for this layout.
    pub fn format_version(self) -> u32 {
        match self {
            Layout::Full => 1,
            Layout::Compact => 2,
        }
    }

    /// The layout of a manifest's `format_version`, if this build reads it.
    pub fn of_version(version: u64) -> Option<Layout> {
        Layout::ALL
            .into_iter()
            .find(|l| u64::from(l.format_version()) == version)
    }

    /// The per-mechanism files, in the order they are written. Slots 0 to 4 and 6 are the
    /// same field in both layouts; slot 5 holds the curve (full) or the scan curve
    /// (compact); compact adds the hashes at slot 7.
    pub fn fields(self) -> &'static [Field] {
        match self {
            Layout::Full => &FIELDS,
            Layout::Compact => &COMPACT_FIELDS,
        }
    }

    /// Bytes per mechanism over all fields.
    pub fn bytes_per_mechanism(self) -> usize {
        self.fields().iter().map(Field::row_bytes).sum()
    }
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Layout {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Layout::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| format!("unknown atlas layout {s:?} (full or compact)"))
    }
}

/// One per-mechanism array of a shard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// File name inside the shard directory.
    pub file: &'static str,
    /// numpy dtype string.
    pub descr: &'static str,
    /// Shape of one row (the leading dimension is the mechanism count).
    pub row_shape: &'static [usize],
    /// Bytes per element.
    pub element_bytes: usize,
}

impl Field {
    /// Bytes per mechanism.
    pub fn row_bytes(&self) -> usize {
        self.row_shape.iter().product::<usize>() * self.element_bytes
    }

    /// Expected file size for `count` rows.
    pub fn file_bytes(&self, count: usize) -> u64 {
        (HEADER_BYTES + count * self.row_bytes()) as u64
    }
}

pub(crate) const IDS: Field = Field {
    file: "ids.npy",
    descr: "<u8",
    row_shape: &[],
    element_bytes: 8,
};
pub(crate) const JOINTS: Field = Field {
    file: "joints.npy",
    descr: "|u1",
    row_shape: &[],
    element_bytes: 1,
};
pub(crate) const GROUND: Field = Field {
    file: "ground.npy",
    descr: "|u1",
    row_shape: &[MAX_JOINTS],
    element_bytes: 1,
};
pub(crate) const ADJACENCY: Field = Field {
    file: "adjacency.npy",
    descr: "<u4",
    row_shape: &[MAX_JOINTS],
    element_bytes: 4,
};
pub(crate) const POSITIONS: Field = Field {
    file: "positions.npy",
    descr: "<f4",
    row_shape: &[MAX_JOINTS, 2],
    element_bytes: 4,
};
pub(crate) const CURVES: Field = Field {
    file: "curves.npy",
    descr: "<f4",
    row_shape: &[CURVE_POINTS, 2],
    element_bytes: 4,
};
pub(crate) const FRAMES: Field = Field {
    file: "frames.npy",
    descr: "<f8",
    row_shape: &[3],
    element_bytes: 8,
};

pub(crate) const SCAN: Field = Field {
    file: "scan.npy",
    descr: "<f2",
    row_shape: &[SCAN_POINTS, 2],
    element_bytes: 2,
};
pub(crate) const HASHES: Field = Field {
    file: "hashes.npy",
    descr: "<u8",
    row_shape: &[],
    element_bytes: 8,
};

/// Every field of the full layout, in the order they are written.
pub const FIELDS: [Field; 7] = [IDS, JOINTS, GROUND, ADJACENCY, POSITIONS, CURVES, FRAMES];
/// Every field of the compact layout, in the order they are written.
pub const COMPACT_FIELDS: [Field; 8] = [
    IDS, JOINTS, GROUND, ADJACENCY, POSITIONS, SCAN, FRAMES, HASHES,
];

/// Field slots shared by both layouts (see [`Layout::fields`]).
pub(crate) mod slot {
    pub const IDS: usize = 0;
    pub const JOINTS: usize = 1;
    pub const GROUND: usize = 2;
    pub const ADJACENCY: usize = 3;
    pub const POSITIONS: usize = 4;
    /// The curve (full) or the scan curve (compact).
    pub const CURVE: usize = 5;
    pub const FRAMES: usize = 6;
    /// Compact only.
    pub const HASHES: usize = 7;
}

/// The exact 128-byte `.npy` (version 1.0) header of `field` with `count` rows.
pub fn npy_header(field: &Field, count: usize) -> [u8; HEADER_BYTES] {
    let mut shape = format!("({count},");
    for (k, d) in field.row_shape.iter().enumerate() {
        if k > 0 {
            shape.push(',');
        }
        shape.push_str(&format!(" {d}"));
    }
    shape.push(')');
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}",
        field.descr
    );
    let mut header = [b' '; HEADER_BYTES];
    header[..6].copy_from_slice(b"\x93NUMPY");
    header[6] = 1;
    header[7] = 0;
    let len = (HEADER_BYTES - 10) as u16;
    header[8..10].copy_from_slice(&len.to_le_bytes());
    let dict = dict.as_bytes();
    assert!(dict.len() < HEADER_BYTES - 11, "npy header too long");
    header[10..10 + dict.len()].copy_from_slice(dict);
    header[HEADER_BYTES - 1] = b'\n';
    header
}

/// Checks a shard file's size and header against the manifest's row count.
pub(crate) fn check_file(path: &Path, field: &Field, count: usize, bytes: &[u8]) -> Result<()> {
    let expected = field.file_bytes(count);
    if bytes.len() as u64 != expected {
        return Err(Error::ShardSize {
            path: path.to_path_buf(),
            expected,
            found: bytes.len() as u64,
        });
    }
    let header = npy_header(field, count);
    if bytes[..HEADER_BYTES] != header {
        let found = String::from_utf8_lossy(&bytes[10..HEADER_BYTES]);
        let wanted = String::from_utf8_lossy(&header[10..]);
        return Err(Error::ShardHeader {
            path: path.to_path_buf(),
            message: format!(
                "found {:?}, expected {:?}",
                found.trim_end(),
                wanted.trim_end()
            ),
        });
    }
    Ok(())
}

/// CRC-32 of a file's data section (the bytes after the header).
pub(crate) fn data_checksum(bytes: &[u8]) -> u32 {
    crc32fast::hash(&bytes[HEADER_BYTES.min(bytes.len())..])
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, synced, then renamed.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut file = std::fs::File::create(&temp).map_err(|e| Error::io(&temp, e))?;
        file.write_all(bytes)
            .and_then(|_| file.sync_all())
            .map_err(|e| Error::io(&temp, e))?;
    }
    std::fs::rename(&temp, path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_128_bytes_and_numpy_shaped() {
        let header = npy_header(&CURVES, 65536);
        assert_eq!(header.len(), 128);
        let text = String::from_utf8_lossy(&header[10..]);
        assert!(
            text.starts_with(
                "{'descr': '<f4', 'fortran_order': False, 'shape': (65536, 200, 2), }"
            )
        );
        assert!(text.ends_with('\n'));
        let ids = String::from_utf8_lossy(&npy_header(&IDS, 7)[10..]).into_owned();
        assert!(ids.contains("'shape': (7,)"), "{ids}");
    }

    #[test]
    fn layouts_have_their_sizes_and_versions() {
        assert_eq!(Layout::Full.bytes_per_mechanism(), 1893);
        assert_eq!(Layout::Compact.bytes_per_mechanism(), 501);
        for layout in Layout::ALL {
            assert_eq!(
                Layout::of_version(layout.format_version().into()),
                Some(layout)
            );
            assert_eq!(layout.name().parse::<Layout>(), Ok(layout));
            let fields = layout.fields();
            assert_eq!(fields[slot::IDS], IDS);
            assert_eq!(fields[slot::POSITIONS], POSITIONS);
            assert_eq!(fields[slot::FRAMES], FRAMES);
        }
        assert_eq!(Layout::Compact.fields()[slot::CURVE], SCAN);
        assert_eq!(Layout::Compact.fields()[slot::HASHES], HASHES);
        assert_eq!(Layout::of_version(3), None);
        assert!(
            "half"
                .parse::<Layout>()
                .unwrap_err()
                .contains("full or compact")
        );
        let scan = String::from_utf8_lossy(&npy_header(&SCAN, 3)[10..]).into_owned();
        assert!(
            scan.contains("'descr': '<f2'") && scan.contains("(3, 50, 2)"),
            "{scan}"
        );
    }

    #[test]
    fn ndarray_npy_reads_our_files() {
        use ndarray_npy::ReadNpyExt;
        let mut bytes = npy_header(&FRAMES, 2).to_vec();
        for v in [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let array = ndarray::Array2::<f64>::read_npy(&bytes[..]).unwrap();
        assert_eq!(array.shape(), &[2, 3]);
        assert_eq!(array[[1, 2]], 6.0);
    }
}
