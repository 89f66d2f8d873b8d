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

/// Every field, in the order they are written.
pub const FIELDS: [Field; 7] = [IDS, JOINTS, GROUND, ADJACENCY, POSITIONS, CURVES, FRAMES];

/// Bytes per mechanism over all fields.
pub fn bytes_per_mechanism() -> usize {
    FIELDS.iter().map(Field::row_bytes).sum()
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
