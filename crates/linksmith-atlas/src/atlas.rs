//! Reading an atlas: [`Atlas::open`] checks the manifest and every shard file's size and
//! header, memory-maps the files, and lends zero-copy views of the stored rows. A compact
//! atlas ([`Layout::Compact`]) recomputes a curve when asked for it ([`Atlas::curve`]) and
//! lends its stored scan curves ([`Atlas::scan_curve`]) zero-copy.
//!
//! Nothing is read into memory up front: a 10-million-mechanism atlas (about 19 GB) opens
//! in milliseconds and pages in what is touched. CRC-32 checksums of the data are checked
//! by [`Atlas::verify`] or [`OpenOptions::verify_checksums`] (that reads every byte).

use std::borrow::Cow;
use std::cell::RefCell;
use std::fs::File;
use std::path::{Path, PathBuf};

use half::f16;

use memmap2::Mmap;
use rayon::prelude::*;

use linksmith_mech::Mechanism;

use crate::error::{Error, Result};
use crate::format::{self, CURVE_POINTS, HEADER_BYTES, Layout, MAX_JOINTS, SCAN_POINTS, slot};
use crate::generate::{SHARDS_DIR, STATE_FILE};
use crate::generator::{CurveRecomputer, mechanism_from_row};
use crate::manifest::{MANIFEST_FILE, Manifest};
use crate::shape::CurveFrame;
use crate::split::{Split, split_of};

/// How [`Atlas::open_with`] checks the files.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OpenOptions {
    /// Also check every shard file's CRC-32 (reads the whole atlas once).
    pub verify_checksums: bool,
}

/// One memory-mapped shard file (header checked).
#[derive(Debug)]
struct MappedFile {
    map: Mmap,
}

impl MappedFile {
    fn data(&self) -> &[u8] {
        &self.map[HEADER_BYTES..]
    }
}

#[derive(Debug)]
struct Shard {
    first_index: usize,
    count: usize,
    /// In the order of the layout's fields ([`Layout::fields`]).
    files: Vec<MappedFile>,
}

/// A stored curve at the exact retriever's scan resolution, borrowed from the memory map.
#[derive(Debug, Clone, Copy)]
pub enum ScanCurve<'a> {
    /// A full atlas's 200-point `f32` curve (scan every [`format::SCAN_STRIDE`]-th point).
    Full(&'a [[f32; 2]]),
    /// A compact atlas's 50-point `f16` scan curve.
    Half(&'a [[f16; 2]]),
}

impl<'a> ScanCurve<'a> {
    /// The points in `f32`: a full curve as stored (no copy), a half-precision one converted
    /// into `buffer` (at least [`SCAN_POINTS`] long; F16C instructions where the CPU has them).
    pub fn points<'b>(self, buffer: &'b mut [[f32; 2]]) -> &'b [[f32; 2]]
    where
        'a: 'b,
    {
        match self {
            ScanCurve::Full(curve) => curve,
            ScanCurve::Half(curve) => {
                use half::slice::HalfFloatSliceExt;
                let out = &mut buffer[..curve.len()];
                curve
                    .as_flattened()
                    .convert_to_f32_slice(out.as_flattened_mut());
                out
            }
        }
    }
}

thread_local! {
    static RECOMPUTER: RefCell<CurveRecomputer> = RefCell::new(CurveRecomputer::default());
}

/// An opened atlas: memory-mapped shards and their manifest. `Send + Sync`; every accessor
/// takes `&self`.
#[derive(Debug)]
pub struct Atlas {
    dir: PathBuf,
    manifest: Manifest,
    shards: Vec<Shard>,
    /// `first_index` of each shard, for lookups.
    starts: Vec<usize>,
}

impl Atlas {
    /// Opens the atlas in `dir`: reads the manifest, checks the format version and every
    /// shard file's presence, size and header (so truncation is detected), and maps them.
    /// Checksums are not read; see [`Atlas::open_with`] and [`Atlas::verify`].
    pub fn open(dir: &Path) -> Result<Atlas> {
        Self::open_with(dir, OpenOptions::default())
    }

    /// [`Atlas::open`] with options.
    pub fn open_with(dir: &Path, options: OpenOptions) -> Result<Atlas> {
        if cfg!(target_endian = "big") {
            return Err(Error::BigEndian);
        }
        let manifest_path = dir.join(MANIFEST_FILE);
        if !manifest_path.exists() {
            if !dir.exists() {
                return Err(Error::io(
                    dir,
                    std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory"),
                ));
            }
            let state = dir.join(STATE_FILE);
            if state.exists() {
                let written = std::fs::read_to_string(&state)
                    .ok()
                    .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                    .and_then(|v| {
                        v.get("shards")?.as_array().map(|shards| {
                            shards
                                .iter()
                                .filter_map(|s| s.get("count")?.as_u64())
                                .sum::<u64>() as usize
                        })
                    })
                    .unwrap_or(0);
                return Err(Error::Incomplete {
                    dir: dir.to_path_buf(),
                    written,
                });
            }
            return Err(Error::NotAnAtlas {
                dir: dir.to_path_buf(),
            });
        }
        let manifest = Manifest::read(&manifest_path)?;
        let mut shards = Vec::with_capacity(manifest.shards.len());
        for entry in &manifest.shards {
            if entry.name.is_empty()
                || !entry
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return Err(Error::Manifest {
                    path: manifest_path.clone(),
                    message: format!("bad shard name {:?}", entry.name),
                });
            }
            let shard_dir = dir.join(SHARDS_DIR).join(&entry.name);
            let fields = manifest.layout.fields();
            let mut files = Vec::with_capacity(fields.len());
            for &field in fields {
                let path = shard_dir.join(field.file);
                let recorded = entry.files.get(field.file).ok_or_else(|| Error::Manifest {
                    path: manifest_path.clone(),
                    message: format!("shard {} lists no {}", entry.name, field.file),
                })?;
                let file = match File::open(&path) {
                    Ok(file) => file,
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                        return Err(Error::MissingShardFile { path });
                    }
                    Err(e) => return Err(Error::io(&path, e)),
                };
                let len = file.metadata().map_err(|e| Error::io(&path, e))?.len();
                let expected = field.file_bytes(entry.count);
                if len != expected || recorded.bytes != expected {
                    return Err(Error::ShardSize {
                        path,
                        expected,
                        found: len,
                    });
                }
                // SAFETY: atlas files are written once into a temporary directory and
                // renamed into place; nothing writes them afterwards. Modifying or truncating
                // a mapped file from outside while it is open is undefined behaviour, as for
                // every memory-mapped reader (numpy's mmap_mode included).
                let map = unsafe { Mmap::map(&file) }.map_err(|e| Error::io(&path, e))?;
                format::check_file(&path, &field, entry.count, &map)?;
                // Alignment for the zero-copy casts: the map is page-aligned and the header
                // is 128 bytes, so this holds; checked once here so accessors cannot panic.
                if !(map.as_ptr() as usize + HEADER_BYTES).is_multiple_of(8) {
                    return Err(Error::ShardHeader {
                        path,
                        message: "data is not 8-byte aligned in memory".into(),
                    });
                }
                files.push(MappedFile { map });
            }
            shards.push(Shard {
                first_index: entry.first_index,
                count: entry.count,
                files,
            });
        }
        let starts = shards.iter().map(|s| s.first_index).collect();
        let atlas = Atlas {
            dir: dir.to_path_buf(),
            manifest,
            shards,
            starts,
        };
        if options.verify_checksums {
            atlas.verify()?;
        }
        Ok(atlas)
    }

    /// Checks every shard file's CRC-32 against the manifest (in parallel over files).
    pub fn verify(&self) -> Result<()> {
        let fields = self.layout().fields();
        let jobs: Vec<(usize, usize)> = (0..self.shards.len())
            .flat_map(|s| (0..fields.len()).map(move |f| (s, f)))
            .collect();
        let results: Vec<Result<()>> = jobs
            .par_iter()
            .map(|&(s, f)| {
                let entry = &self.manifest.shards[s];
                let field = fields[f];
                let expected = entry.files[field.file].crc32;
                let found = format::data_checksum(&self.shards[s].files[f].map);
                if found != expected {
                    Err(Error::Checksum {
                        path: self.dir.join(SHARDS_DIR).join(&entry.name).join(field.file),
                        expected,
                        found,
                    })
                } else {
                    Ok(())
                }
            })
            .collect();
        results.into_iter().collect()
    }

    /// Number of mechanisms.
    pub fn len(&self) -> usize {
        self.manifest.count
    }

    /// True when the atlas holds no mechanism.
    pub fn is_empty(&self) -> bool {
        self.manifest.count == 0
    }

    /// The atlas directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// How the atlas stores its curves.
    pub fn layout(&self) -> Layout {
        self.manifest.layout
    }

    /// Shard and row of atlas index `index`. Panics when out of range.
    fn locate(&self, index: usize) -> (&Shard, usize) {
        assert!(
            index < self.len(),
            "atlas index {index} out of range (atlas of {})",
            self.len()
        );
        let s = self.starts.partition_point(|&start| start <= index) - 1;
        let shard = &self.shards[s];
        (shard, index - shard.first_index)
    }

    fn row<T: bytemuck::Pod>(&self, index: usize, field: usize, per_row: usize) -> &[T] {
        let (shard, row) = self.locate(index);
        let data: &[T] = bytemuck::cast_slice(shard.files[field].data());
        &data[row * per_row..(row + 1) * per_row]
    }

    /// The mechanism's id (the split hashes it): its generation index, or its row in the
    /// imported source.
    pub fn id(&self, index: usize) -> u64 {
        self.row::<u64>(index, slot::IDS, 1)[0]
    }

    /// Number of joints of mechanism `index`.
    pub fn joint_count(&self, index: usize) -> usize {
        usize::from(self.row::<u8>(index, slot::JOINTS, 1)[0])
    }

    /// The mechanism's curve: 200 points of the target joint's path over a full crank
    /// turn, equidistant along the arc length (closed), centred at their centroid and scaled
    /// to unit RMS radius, not rotated. Zero-copy from the memory map of a full atlas;
    /// recomputed by simulation in a compact one (about 150 us, bit for bit the curve the
    /// generator made).
    ///
    /// Panics if a compact atlas's row no longer simulates, which only happens when the
    /// files were altered after writing; [`Atlas::try_curve`] returns the error instead.
    pub fn curve(&self, index: usize) -> Cow<'_, [[f32; 2]]> {
        self.try_curve(index)
            .unwrap_or_else(|error| panic!("{error}"))
    }

    /// [`Atlas::curve`] returning the error of an altered compact row.
    pub fn try_curve(&self, index: usize) -> Result<Cow<'_, [[f32; 2]]>> {
        match self.layout() {
            Layout::Full => Ok(Cow::Borrowed(self.row::<[f32; 2]>(
                index,
                slot::CURVE,
                CURVE_POINTS,
            ))),
            Layout::Compact => {
                let mut curve = vec![[0.0f32; 2]; CURVE_POINTS];
                RECOMPUTER
                    .with_borrow_mut(|r| {
                        r.curve(
                            self.joint_count(index),
                            self.ground(index),
                            self.adjacency(index),
                            self.positions(index),
                            &mut curve,
                        )
                    })
                    .map_err(|message| Error::InvalidMechanism {
                        dir: self.dir.clone(),
                        index,
                        message,
                    })?;
                Ok(Cow::Owned(curve))
            }
        }
    }

    /// The stored curve at scan resolution (what the exact retriever scans), zero-copy.
    pub fn scan_curve(&self, index: usize) -> ScanCurve<'_> {
        match self.layout() {
            Layout::Full => ScanCurve::Full(self.row::<[f32; 2]>(index, slot::CURVE, CURVE_POINTS)),
            Layout::Compact => {
                ScanCurve::Half(self.row::<[f16; 2]>(index, slot::CURVE, SCAN_POINTS))
            }
        }
    }

    /// All curves of one shard as one `[count * 200]` slice. Shards cover consecutive
    /// indices from [`Atlas::shard_range`]. Zero-copy from a full atlas; a compact atlas
    /// recomputes them (in parallel).
    pub fn shard_curves(&self, shard: usize) -> Result<Cow<'_, [[f32; 2]]>> {
        if self.layout() == Layout::Full {
            return Ok(Cow::Borrowed(bytemuck::cast_slice(
                self.shards[shard].files[slot::CURVE].data(),
            )));
        }
        let curves = self
            .shard_range(shard)
            .into_par_iter()
            .map(|index| self.try_curve(index).map(Cow::into_owned))
            .collect::<Result<Vec<_>>>()?;
        Ok(Cow::Owned(curves.into_iter().flatten().collect()))
    }

    /// Number of shards.
    pub fn shard_count(&self) -> usize {
        self.shards.len()
    }

    /// Atlas indices of shard `shard`.
    pub fn shard_range(&self, shard: usize) -> std::ops::Range<usize> {
        let s = &self.shards[shard];
        s.first_index..s.first_index + s.count
    }

    /// Where the curve sits: `path = centroid + scale * curve`.
    pub fn curve_frame(&self, index: usize) -> CurveFrame {
        let f = self.row::<f64>(index, slot::FRAMES, 3);
        CurveFrame {
            centroid: [f[0], f[1]],
            scale: f[2],
        }
    }

    /// Joint positions (padded to 20; the first [`Atlas::joint_count`] are real).
    pub fn positions(&self, index: usize) -> &[[f32; 2]] {
        self.row::<[f32; 2]>(index, slot::POSITIONS, MAX_JOINTS)
    }

    /// Ground flags (1 = ground), padded to 20.
    pub fn ground(&self, index: usize) -> &[u8] {
        self.row::<u8>(index, slot::GROUND, MAX_JOINTS)
    }

    /// Adjacency rows: bit `j` of row `i` is set when a link joins joints `i` and `j`.
    pub fn adjacency(&self, index: usize) -> &[u32] {
        self.row::<u32>(index, slot::ADJACENCY, MAX_JOINTS)
    }

    /// Mechanism `index`, validated: crank `[0, 1]`, target the last joint, full turn
    /// (`crank_angle_range` unset), positions at crank angle 0 of the stored path.
    ///
    /// Panics if the stored row does not validate, which only happens when the files were
    /// altered after writing; [`Atlas::try_mechanism`] returns the error instead
    /// ([`Atlas::verify`] detects such alterations).
    pub fn mechanism(&self, index: usize) -> Mechanism {
        self.try_mechanism(index)
            .unwrap_or_else(|error| panic!("{error}"))
    }

    /// [`Atlas::mechanism`] returning validation errors.
    pub fn try_mechanism(&self, index: usize) -> Result<Mechanism> {
        mechanism_from_row(
            self.joint_count(index),
            self.ground(index),
            self.adjacency(index),
            self.positions(index),
        )
        .map_err(|e| Error::InvalidMechanism {
            dir: self.dir.clone(),
            index,
            message: e.to_string(),
        })
    }

    /// Train, validation or test, by a stable hash of the mechanism's id.
    pub fn split(&self, index: usize) -> Split {
        split_of(self.id(index), &self.manifest.split)
    }

    /// The held-out "atlas test subset": the first `count` indices in the test split (fewer
    /// if the atlas has fewer test mechanisms). Deterministic, and a prefix of the same
    /// list for a larger atlas of the same seed.
    pub fn test_subset(&self, count: usize) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.split(i) == Split::Test)
            .take(count)
            .collect()
    }
}
