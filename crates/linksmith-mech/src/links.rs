//! The LINKS/LInK array layout: per mechanism an adjacency matrix (n x n, 0/1), positions
//! (n x 2) and node types (1 = ground), padded with unconnected ground joints to 20 joints.
//! The crank is joint 0 (pivot) to joint 1 (tip) and the target is the last real joint.
//!
//! Reads `.npz` archives (keys `A`/`connectivity`, `x0`, `node_type`/`node_types`, optional
//! `n_joints`) and directories of `.npy` files (`connectivity.npy`, `x0.npy`,
//! `node_types.npy`), accepting any integer, float or bool element type; writes `.npz`.

use std::fs::File;
use std::path::Path;

use ndarray::{Array1, Array2, Array3, ArrayD, Axis, IxDyn};
use ndarray_npy::{NpzReader, NpzWriter, ReadNpyExt};

use crate::error::{Error, Result};
use crate::mechanism::{Mechanism, MechanismJson};

/// Mechanisms in the array layout, one row per mechanism, padded to `width` joints.
#[derive(Debug, Clone, PartialEq)]
pub struct LinksArrays {
    /// `[N, width, width]` adjacency, 1 where a link joins two joints.
    pub adjacency: Array3<u8>,
    /// `[N, width, 2]` joint positions.
    pub positions: Array3<f64>,
    /// `[N, width]`, 1 for ground joints.
    pub node_types: Array2<u8>,
    /// Real joint count per mechanism (the rest is padding).
    pub joint_counts: Array1<i32>,
}

impl LinksArrays {
    /// Number of mechanisms.
    pub fn len(&self) -> usize {
        self.adjacency.len_of(Axis(0))
    }

    /// True when there are no mechanisms.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Mechanism `index` as a validated [`Mechanism`] (crank 0 -> 1, target the last joint).
    pub fn mechanism(&self, index: usize, source_name: &str) -> Result<Mechanism> {
        let width = self.adjacency.len_of(Axis(1));
        let n = usize::try_from(self.joint_counts[index]).unwrap_or(0);
        if n < 3 || n > width {
            return Err(arrays_error(
                source_name,
                format!("mechanism {index}: joint count {n} is outside 3..={width}"),
            ));
        }
        let mut edges = Vec::new();
        for i in 0..n {
            for j in (i + 1)..n {
                let a = self.adjacency[[index, i, j]];
                let b = self.adjacency[[index, j, i]];
                if a != b {
                    return Err(arrays_error(
                        source_name,
                        format!("mechanism {index}: adjacency is not symmetric at ({i}, {j})"),
                    ));
                }
                if a != 0 {
                    edges.push([i, j]);
                }
            }
        }
        let spec = MechanismJson {
            name: None,
            units: None,
            positions: (0..n)
                .map(|j| [self.positions[[index, j, 0]], self.positions[[index, j, 1]]])
                .collect(),
            ground: (0..n).map(|j| self.node_types[[index, j]] == 1).collect(),
            edges,
            crank: [0, 1],
            target: n - 1,
            crank_angle_range: None,
            extra: Default::default(),
        };
        Mechanism::new(spec)
            .map_err(|error| arrays_error(source_name, format!("mechanism {index}: {error}")))
    }

    /// All mechanisms, validated.
    pub fn mechanisms(&self, source_name: &str) -> Result<Vec<Mechanism>> {
        (0..self.len())
            .map(|index| self.mechanism(index, source_name))
            .collect()
    }

    /// Packs mechanisms into the layout. Each must already be numbered the LINKS way: crank
    /// 0 -> 1, target the last joint, every free joint solvable from lower-numbered joints.
    pub fn from_mechanisms(mechanisms: &[Mechanism], width: usize) -> Result<Self> {
        let count = mechanisms.len();
        let mut arrays = Self {
            adjacency: Array3::zeros((count, width, width)),
            positions: Array3::zeros((count, width, 2)),
            node_types: Array2::ones((count, width)),
            joint_counts: Array1::zeros(count),
        };
        for (index, mechanism) in mechanisms.iter().enumerate() {
            let n = mechanism.joint_count();
            let crank = mechanism.crank();
            let problem = if n > width {
                Some(format!("{n} joints do not fit in {width}"))
            } else if crank.pivot != 0 || crank.tip != 1 {
                Some("the crank must be joint 0 -> joint 1".to_string())
            } else if mechanism.target() != n - 1 {
                Some("the target must be the last joint".to_string())
            } else if mechanism
                .solve_order()
                .steps()
                .iter()
                .any(|step| step.parents.iter().any(|&p| p > step.joint))
            {
                Some("joints are not sorted in solving order".to_string())
            } else {
                None
            };
            if let Some(problem) = problem {
                return Err(arrays_error(
                    "LINKS layout",
                    format!("mechanism {index}: {problem}"),
                ));
            }
            for &[i, j] in mechanism.edges() {
                arrays.adjacency[[index, i, j]] = 1;
                arrays.adjacency[[index, j, i]] = 1;
            }
            for (j, p) in mechanism.positions().iter().enumerate() {
                arrays.positions[[index, j, 0]] = p[0];
                arrays.positions[[index, j, 1]] = p[1];
                arrays.node_types[[index, j]] = u8::from(mechanism.ground()[j]);
            }
            arrays.joint_counts[index] = n as i32;
        }
        Ok(arrays)
    }

    /// Writes an `.npz` with keys `A` (u8), `x0` (f64), `node_type` (u8), `n_joints` (i32).
    pub fn write_npz(&self, path: &Path) -> Result<()> {
        let io = |e: std::io::Error| Error::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let file = File::create(path).map_err(io)?;
        let mut writer = NpzWriter::new_compressed(file);
        let result = writer
            .add_array("A", &self.adjacency)
            .and_then(|_| writer.add_array("x0", &self.positions))
            .and_then(|_| writer.add_array("node_type", &self.node_types))
            .and_then(|_| writer.add_array("n_joints", &self.joint_counts));
        result.map_err(|e| arrays_error(&path.display().to_string(), e.to_string()))?;
        writer
            .finish()
            .map_err(|e| arrays_error(&path.display().to_string(), e.to_string()))?;
        Ok(())
    }

    /// Reads an `.npz` archive in the LINKS layout.
    pub fn read_npz(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let file = File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut npz = NpzReader::new(file).map_err(|e| arrays_error(&name, e.to_string()))?;
        let keys: Vec<String> = npz
            .names()
            .map_err(|e| arrays_error(&name, e.to_string()))?
            .into_iter()
            .map(|k| k.trim_end_matches(".npy").to_string())
            .collect();
        let pick = |options: &[&str]| -> Result<String> {
            options
                .iter()
                .find(|o| keys.iter().any(|k| k == *o))
                .map(|o| o.to_string())
                .ok_or_else(|| {
                    arrays_error(
                        &name,
                        format!(
                            "no array named {} (found: {})",
                            options.join(" or "),
                            keys.join(", ")
                        ),
                    )
                })
        };
        let adjacency = read_npz_any(&mut npz, &pick(&["A", "connectivity"])?, &name)?;
        let positions = read_npz_any(&mut npz, &pick(&["x0", "positions"])?, &name)?;
        let node_types = read_npz_any(&mut npz, &pick(&["node_type", "node_types"])?, &name)?;
        let joint_counts = match pick(&["n_joints"]) {
            Ok(key) => Some(read_npz_any(&mut npz, &key, &name)?),
            Err(_) => None,
        };
        Self::assemble(adjacency, positions, node_types, joint_counts, &name)
    }

    /// Reads a directory of LINKS `.npy` files: `connectivity.npy` `[N, 20, 20]`, `x0.npy`
    /// `[N, 20, 2]`, `node_types.npy` `[N, 20]` or `[N, 20, 1]`.
    pub fn read_npy_dir(dir: &Path) -> Result<Self> {
        let name = dir.display().to_string();
        let read = |file: &str| read_npy_any(&dir.join(file));
        Self::assemble(
            read("connectivity.npy")?,
            read("x0.npy")?,
            read("node_types.npy")?,
            None,
            &name,
        )
    }

    /// Mechanisms from in-memory arrays of any numeric type (as f64): adjacency
    /// `[N, n, n]`, positions `[N, n, 2]`, node types `[N, n]` (or `[N, n, 1]`; nonzero =
    /// ground) and optional joint counts `[N]` (without them each count ends at the last
    /// linked joint). `name` is what errors call the source.
    pub fn from_arrays(
        adjacency: ArrayD<f64>,
        positions: ArrayD<f64>,
        node_types: ArrayD<f64>,
        joint_counts: Option<ArrayD<f64>>,
        name: &str,
    ) -> Result<Self> {
        Self::assemble(adjacency, positions, node_types, joint_counts, name)
    }

    fn assemble(
        adjacency: ArrayD<f64>,
        positions: ArrayD<f64>,
        node_types: ArrayD<f64>,
        joint_counts: Option<ArrayD<f64>>,
        name: &str,
    ) -> Result<Self> {
        let shape = adjacency.shape().to_vec();
        if shape.len() != 3 || shape[1] != shape[2] {
            return Err(arrays_error(
                name,
                format!("adjacency must be [N, n, n], got {shape:?}"),
            ));
        }
        let (count, width) = (shape[0], shape[1]);
        if positions.shape() != [count, width, 2] {
            return Err(arrays_error(
                name,
                format!(
                    "positions must be [{count}, {width}, 2], got {:?}",
                    positions.shape()
                ),
            ));
        }
        let node_types = match node_types.shape() {
            [c, w] if *c == count && *w == width => node_types,
            [c, w, 1] if *c == count && *w == width => node_types
                .into_shape_with_order(IxDyn(&[count, width]))
                .map_err(|e| arrays_error(name, e.to_string()))?,
            other => {
                return Err(arrays_error(
                    name,
                    format!("node types must be [{count}, {width}], got {other:?}"),
                ));
            }
        };
        let adjacency_u8 = adjacency.mapv(|v| u8::from(v != 0.0));
        let joint_counts = match joint_counts {
            Some(counts) if counts.len() == count => counts.iter().map(|&v| v as i32).collect(),
            Some(counts) => {
                return Err(arrays_error(
                    name,
                    format!(
                        "n_joints has {} entries for {count} mechanisms",
                        counts.len()
                    ),
                ));
            }
            // Padding joints are unconnected: the real count ends at the last linked joint.
            None => (0..count)
                .map(|m| {
                    (0..width)
                        .rev()
                        .find(|&j| (0..width).any(|k| adjacency_u8[[m, j, k]] != 0))
                        .map_or(0, |j| j as i32 + 1)
                })
                .collect(),
        };
        Ok(Self {
            adjacency: adjacency_u8
                .into_dimensionality()
                .map_err(|e| arrays_error(name, e.to_string()))?,
            positions: positions
                .into_dimensionality()
                .map_err(|e| arrays_error(name, e.to_string()))?,
            node_types: node_types
                .mapv(|v| u8::from(v != 0.0))
                .into_dimensionality()
                .map_err(|e| arrays_error(name, e.to_string()))?,
            joint_counts,
        })
    }
}

fn arrays_error(source_name: &str, message: String) -> Error {
    Error::Arrays {
        source_name: source_name.to_string(),
        message,
    }
}

/// Reads one array of an npz whatever its numeric element type, as f64.
fn read_npz_any(npz: &mut NpzReader<File>, key: &str, name: &str) -> Result<ArrayD<f64>> {
    macro_rules! try_types {
        ($($t:ty),*) => {{
            $(
                if let Ok(a) = npz.by_name::<ndarray::OwnedRepr<$t>, IxDyn>(key) {
                    return Ok(a.mapv(|v| v as f64));
                }
            )*
        }};
    }
    try_types!(f64, f32, u8, i8, i16, i32, i64, u16, u32, u64);
    if let Ok(a) = npz.by_name::<ndarray::OwnedRepr<bool>, IxDyn>(key) {
        return Ok(a.mapv(|v| f64::from(u8::from(v))));
    }
    Err(arrays_error(
        name,
        format!("array {key} has an unsupported element type or is corrupt"),
    ))
}

/// Reads one `.npy` file whatever its numeric element type, as f64.
fn read_npy_any(path: &Path) -> Result<ArrayD<f64>> {
    let name = path.display().to_string();
    let open = || {
        File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    macro_rules! try_types {
        ($($t:ty),*) => {{
            $(
                if let Ok(a) = ArrayD::<$t>::read_npy(open()?) {
                    return Ok(a.mapv(|v| v as f64));
                }
            )*
        }};
    }
    try_types!(f64, f32, u8, i8, i16, i32, i64, u16, u32, u64);
    if let Ok(a) = ArrayD::<bool>::read_npy(open()?) {
        return Ok(a.mapv(|v| f64::from(u8::from(v))));
    }
    Err(arrays_error(
        &name,
        "unsupported element type or not a valid .npy file".to_string(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_npz() {
        let four_bar = Mechanism::from_json_str(
            r#"{"positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
                "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#,
            "t",
        )
        .unwrap();
        let arrays = LinksArrays::from_mechanisms(std::slice::from_ref(&four_bar), 20).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.npz");
        arrays.write_npz(&path).unwrap();
        let back = LinksArrays::read_npz(&path).unwrap();
        assert_eq!(back, arrays);
        assert_eq!(back.mechanism(0, "m").unwrap(), four_bar);
    }

    #[test]
    fn unsorted_mechanism_is_refused() {
        let reversed = Mechanism::from_json_str(
            r#"{"positions": [[3,2],[3,0],[0,1],[0,0]], "ground": [false,true,false,true],
                "edges": [[3,2],[2,0],[1,0]], "crank": [3,2], "target": 0}"#,
            "t",
        )
        .unwrap();
        let error = LinksArrays::from_mechanisms(&[reversed], 20).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("crank must be joint 0 -> joint 1")
        );
    }
}
