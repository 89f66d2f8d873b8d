//! The atlas manifest (`manifest.json`): format version, where the mechanisms came from
//! (generator settings and seed, or the imported source), counts and statistics, the split
//! rule, and each shard's row count and per-file checksums. It is written last, after every
//! shard, so an atlas with a manifest is complete.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::format::Layout;
use crate::options::GenerateOptions;

/// Newest on-disk format version this build writes and reads: 1 is the full layout, 2 the
/// compact one ([`crate::format::Layout::format_version`]).
pub const FORMAT_VERSION: u32 = 2;
/// The `format` field of every manifest.
pub const FORMAT_NAME: &str = "linksmith-atlas";
/// Name of the manifest file in an atlas directory.
pub const MANIFEST_FILE: &str = "manifest.json";

/// Size and checksum of one shard file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileEntry {
    /// File size in bytes (header included).
    pub bytes: u64,
    /// CRC-32 (IEEE) of the data after the 128-byte header.
    pub crc32: u32,
}

/// One shard: a directory `shards/NAME/` with one `.npy` file per field.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardEntry {
    /// Directory name under `shards/`.
    pub name: String,
    /// Atlas index of the shard's first mechanism.
    pub first_index: usize,
    /// Mechanisms in the shard.
    pub count: usize,
    /// Generator chunks `[start, end)` the shard was filled from (generated atlases).
    #[serde(default)]
    pub chunks: [u64; 2],
    /// Per file name: size and checksum.
    pub files: BTreeMap<String, FileEntry>,
}

/// Counters of the generator for one joint count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct JointStatistics {
    /// Topologies grown.
    pub topologies: u64,
    /// Position sets started (one per attempt at a complete mechanism).
    pub position_sets: u64,
    /// Random joint positions drawn.
    pub joint_samples: u64,
    /// Position sets abandoned because a joint could not be placed within the tries.
    pub unplaceable: u64,
    /// Rejected: target path of negligible size.
    pub too_small: u64,
    /// Rejected: target path is nearly a circle.
    pub near_circle: u64,
    /// Rejected by the mechanism model's validation (e.g. coinciding joints).
    pub invalid: u64,
    /// Rejected: locks somewhere in the 2000-step full-turn check.
    pub locked: u64,
    /// Rejected: near-duplicate of an earlier curve.
    pub duplicates: u64,
    /// Generated but beyond the requested count (the end of the last chunk).
    pub surplus: u64,
    /// Stored in the atlas.
    pub accepted: u64,
}

impl JointStatistics {
    /// Number of counters.
    pub const COUNTERS: usize = 11;

    /// The counters in field order.
    pub fn counters(&self) -> [u64; Self::COUNTERS] {
        [
            self.topologies,
            self.position_sets,
            self.joint_samples,
            self.unplaceable,
            self.too_small,
            self.near_circle,
            self.invalid,
            self.locked,
            self.duplicates,
            self.surplus,
            self.accepted,
        ]
    }

    /// Counters from their field-order array (the inverse of [`Self::counters`]).
    pub fn from_counters(c: &[u64]) -> Self {
        Self {
            topologies: c[0],
            position_sets: c[1],
            joint_samples: c[2],
            unplaceable: c[3],
            too_small: c[4],
            near_circle: c[5],
            invalid: c[6],
            locked: c[7],
            duplicates: c[8],
            surplus: c[9],
            accepted: c[10],
        }
    }

    /// Adds another set of counters.
    pub fn add(&mut self, other: &JointStatistics) {
        self.topologies += other.topologies;
        self.position_sets += other.position_sets;
        self.joint_samples += other.joint_samples;
        self.unplaceable += other.unplaceable;
        self.too_small += other.too_small;
        self.near_circle += other.near_circle;
        self.invalid += other.invalid;
        self.locked += other.locked;
        self.duplicates += other.duplicates;
        self.surplus += other.surplus;
        self.accepted += other.accepted;
    }

    /// Stored mechanisms per position set started.
    pub fn acceptance_rate(&self) -> f64 {
        if self.position_sets == 0 {
            0.0
        } else {
            self.accepted as f64 / self.position_sets as f64
        }
    }
}

/// What an atlas holds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Statistics {
    /// Mechanisms per joint count.
    pub counts_by_joints: BTreeMap<usize, u64>,
    /// Mechanisms per number of ground joints (crank pivot included).
    pub ground_joints: BTreeMap<usize, u64>,
    /// Generator counters per joint count (empty for imported atlases).
    pub generator: BTreeMap<usize, JointStatistics>,
}

impl Statistics {
    /// Adds another set of statistics.
    pub fn add(&mut self, other: &Statistics) {
        for (&n, &c) in &other.counts_by_joints {
            *self.counts_by_joints.entry(n).or_default() += c;
        }
        for (&g, &c) in &other.ground_joints {
            *self.ground_joints.entry(g).or_default() += c;
        }
        for (&n, s) in &other.generator {
            self.generator.entry(n).or_default().add(s);
        }
    }

    /// Counters summed over all joint counts.
    pub fn generator_total(&self) -> JointStatistics {
        let mut total = JointStatistics::default();
        for s in self.generator.values() {
            total.add(s);
        }
        total
    }

    /// Mean number of ground joints per mechanism.
    pub fn mean_ground_joints(&self) -> f64 {
        let (sum, count) = self
            .ground_joints
            .iter()
            .fold((0u64, 0u64), |(s, c), (&g, &k)| (s + g as u64 * k, c + k));
        if count == 0 {
            0.0
        } else {
            sum as f64 / count as f64
        }
    }

    /// A text table of the counts per joint number (with the generator's acceptance and
    /// rejection counts, where there are any) and a line about ground joints, as `linksmith
    /// atlas` prints it.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::from(
            "joints  mechanisms  acceptance  unplaceable  too-small  near-circle  locked  duplicates\n",
        );
        // Writing to a String cannot fail.
        for (&n, &count) in &self.counts_by_joints {
            let _ = match self.generator.get(&n) {
                Some(g) => writeln!(
                    out,
                    "{n:>6}  {count:>10}  {:>9.1}%  {:>11}  {:>9}  {:>11}  {:>6}  {:>10}",
                    100.0 * g.acceptance_rate(),
                    g.unplaceable,
                    g.too_small,
                    g.near_circle,
                    g.locked,
                    g.duplicates
                ),
                None => writeln!(out, "{n:>6}  {count:>10}"),
            };
        }
        let ground: Vec<String> = self
            .ground_joints
            .iter()
            .map(|(g, c)| format!("{g}: {c}"))
            .collect();
        let _ = writeln!(
            out,
            "ground joints per mechanism: mean {:.2} ({})",
            self.mean_ground_joints(),
            ground.join(", ")
        );
        out
    }
}

/// How mechanisms are split into train, validation and test sets (see [`crate::Split`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitRule {
    /// Salt mixed into the id hash.
    pub salt: u64,
    /// Test share, in parts per 10,000.
    pub test_per_10000: u32,
    /// Validation share, in parts per 10,000.
    pub validation_per_10000: u32,
}

impl Default for SplitRule {
    fn default() -> Self {
        Self {
            salt: 0x4c49_4e4b_5350_4c54, // "LINKSPLT"
            test_per_10000: 100,
            validation_per_10000: 100,
        }
    }
}

/// Where the mechanisms came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Source {
    /// Made by [`crate::generate`].
    Generated {
        /// The options (seed included).
        options: GenerateOptions,
        /// Mechanisms per generator chunk (fixed by the format; part of the determinism).
        chunk_size: usize,
    },
    /// Imported from LINKS/LInK `.npy` arrays.
    Imported {
        /// The source directory as given.
        from: String,
        /// Rows in the source.
        source_rows: usize,
        /// Rows skipped, by reason.
        skipped: BTreeMap<String, usize>,
    },
}

/// The contents of `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always `"linksmith-atlas"`.
    pub format: String,
    /// The layout's format version ([`Layout::format_version`]).
    pub format_version: u32,
    /// How curves are stored (absent in version 1 manifests: full).
    #[serde(default = "Layout::legacy")]
    pub layout: Layout,
    /// The writing program and version.
    pub created_by: String,
    /// Mechanisms in the atlas.
    pub count: usize,
    /// Joints per padded row (20).
    pub max_joints: usize,
    /// Points per stored curve (200).
    pub curve_points: usize,
    /// Where the mechanisms came from.
    pub source: Source,
    /// Counts and generator statistics.
    pub statistics: Statistics,
    /// The train/validation/test rule.
    pub split: SplitRule,
    /// The shards, in index order.
    pub shards: Vec<ShardEntry>,
}

impl Manifest {
    /// Total bytes of the shard files.
    pub fn total_bytes(&self) -> u64 {
        self.shards
            .iter()
            .flat_map(|s| s.files.values())
            .map(|f| f.bytes)
            .sum()
    }

    /// The generation options, for generated atlases.
    pub fn generate_options(&self) -> Option<&GenerateOptions> {
        match &self.source {
            Source::Generated { options, .. } => Some(options),
            Source::Imported { .. } => None,
        }
    }

    /// Reads and checks format name and version.
    pub fn read(path: &Path) -> Result<Manifest> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| Error::Manifest {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        if value.get("format").and_then(|f| f.as_str()) != Some(FORMAT_NAME) {
            return Err(Error::Manifest {
                path: path.to_path_buf(),
                message: format!("\"format\" is not \"{FORMAT_NAME}\""),
            });
        }
        let version = value
            .get("format_version")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| Error::Manifest {
                path: path.to_path_buf(),
                message: "no \"format_version\" number".into(),
            })?;
        let Some(layout) = Layout::of_version(version) else {
            return Err(Error::Version {
                path: path.to_path_buf(),
                found: u32::try_from(version).unwrap_or(u32::MAX),
                expected: FORMAT_VERSION,
            });
        };
        let manifest: Manifest = serde_json::from_value(value).map_err(|e| Error::Manifest {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let problem = if manifest.layout != layout {
            Some(format!(
                "layout {} in a format version {version} manifest (version {} is {})",
                manifest.layout,
                layout.format_version(),
                layout
            ))
        } else if manifest.max_joints != crate::format::MAX_JOINTS {
            Some(format!(
                "max_joints is {}, expected 20",
                manifest.max_joints
            ))
        } else if manifest.curve_points != crate::format::CURVE_POINTS {
            Some(format!(
                "curve_points is {}, expected 200",
                manifest.curve_points
            ))
        } else if manifest.shards.iter().map(|s| s.count).sum::<usize>() != manifest.count {
            Some("shard counts do not add up to count".into())
        } else {
            let mut next = 0;
            let mut bad = None;
            for s in &manifest.shards {
                if s.first_index != next || s.count == 0 {
                    bad = Some(format!("shard {} does not start at index {next}", s.name));
                    break;
                }
                next += s.count;
            }
            bad
        };
        if let Some(message) = problem {
            return Err(Error::Manifest {
                path: path.to_path_buf(),
                message,
            });
        }
        Ok(manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_a_row_per_joint_count() {
        let mut statistics = Statistics::default();
        statistics.counts_by_joints.insert(8, 28);
        statistics.counts_by_joints.insert(10, 2);
        statistics.ground_joints.insert(3, 30);
        statistics.generator.insert(
            8,
            JointStatistics {
                position_sets: 32,
                accepted: 28,
                unplaceable: 2,
                duplicates: 2,
                ..Default::default()
            },
        );
        let table = statistics.table();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 4, "{table}");
        assert!(lines[0].starts_with("joints  mechanisms  acceptance"));
        assert_eq!(
            lines[1],
            "     8          28       87.5%            2          0            0       0           2"
        );
        // Imported atlases have no generator counters: counts only.
        assert_eq!(lines[2], "    10           2");
        assert_eq!(lines[3], "ground joints per mechanism: mean 3.00 (3: 30)");
    }
}
