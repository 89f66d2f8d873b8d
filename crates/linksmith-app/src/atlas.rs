//! Atlases for the front ends: which atlas a run uses (a given directory, or the default
//! atlas, built on first use), generating and importing one with [`Progress`] events, and
//! what `atlas info` and `atlas sample` show ([`AtlasInfo`], [`sample_atlas`]).

use std::fmt;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use linksmith_atlas::manifest::Source;
use linksmith_atlas::{
    Atlas, GenerateOptions, GenerateSummary, ImportSummary, OpenOptions, PartSummary, ShardSpec,
    Split, Statistics,
};
use linksmith_mech::{MAX_JOINTS, Mechanism};
use rand::SeedableRng;
use serde::Serialize;

use crate::Progress;
use crate::progress::RunningTotal;
use linksmith_store::Location;

/// Mechanisms in the default atlas.
pub const DEFAULT_ATLAS_SIZE: usize = 1_000_000;

/// How the default atlas is generated, with `count` mechanisms: joint counts from 5, since
/// four-joint mechanisms only trace circular arcs (the target rides on the rocker) and
/// small mechanisms must be there for `--max-joints` queries and the joints-versus-error
/// front.
pub fn default_atlas_options(count: usize) -> GenerateOptions {
    GenerateOptions {
        count,
        joints: 5..=20,
        ..Default::default()
    }
}

/// Joint counts to generate, inclusive, as front ends take them: `8..20` (or `8..=20`), or
/// one number; within `4..20`. Written back as `8..20`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointRange(pub RangeInclusive<usize>);

impl FromStr for JointRange {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let number = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| format!("{s:?} is not a joint count"))
        };
        let range = if let Some((a, b)) = text.split_once("..") {
            number(a)?..=number(b.trim_start_matches('='))?
        } else {
            let n = number(text)?;
            n..=n
        };
        if *range.start() < 4 || *range.end() > MAX_JOINTS || range.start() > range.end() {
            return Err(format!(
                "joint range {text} must lie within 4..{MAX_JOINTS}"
            ));
        }
        Ok(Self(range))
    }
}

impl fmt::Display for JointRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..{}", self.0.start(), self.0.end())
    }
}

/// The generator waits for the directory's lock in silence: say why nothing happens.
fn note_if_locked(dir: &Path, progress: &(dyn Fn(Progress) + Sync)) -> linksmith_atlas::Result<()> {
    if linksmith_atlas::DirLock::try_acquire(dir)?.is_none() {
        progress(Progress::Note(format!(
            "another process is writing the atlas {}; waiting for it to finish (lock {})",
            dir.display(),
            linksmith_atlas::lock_path(dir).display()
        )));
    }
    Ok(())
}

/// The generator's reports as `Advance` events up to its done count, with its rate as the
/// value "mechanisms/s".
fn generation_events(
    progress: &(dyn Fn(Progress) + Sync),
) -> impl Fn(linksmith_atlas::GenerateProgress) + '_ {
    let total = RunningTotal::new(progress);
    move |event| {
        total.reach(event.done);
        progress(Progress::Value {
            name: "mechanisms/s".into(),
            value: event.rate(),
        });
    }
}

/// Generates (or resumes) an atlas in `dir`: a stage named "atlas" over `options.count`
/// mechanisms, with the rate as the value "mechanisms/s".
pub fn generate_atlas(
    dir: &Path,
    options: &GenerateOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> linksmith_atlas::Result<GenerateSummary> {
    note_if_locked(dir, progress)?;
    progress(Progress::Stage {
        name: "atlas".into(),
        total: options.count,
    });
    let on_event = generation_events(progress);
    linksmith_atlas::generate(dir, options, &on_event, cancel)
}

/// Writes shard `shard` of the atlas `options` describe as a part directory at `out`
/// ([`linksmith_atlas::generate_part`]): a stage named "atlas part" over its mechanisms. A
/// remote `out` is written locally, then uploaded with `part.json` last.
pub fn generate_atlas_part(
    out: &Location,
    options: &GenerateOptions,
    shard: ShardSpec,
    planned_chunks: Option<u64>,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<PartSummary> {
    let planned = planned_chunks.unwrap_or_else(|| linksmith_atlas::planned_chunks(options.count));
    let staged = linksmith_store::stage_output(out, None)?;
    progress(Progress::Stage {
        name: format!("atlas part {shard}"),
        total: shard.range(planned as usize).len() * linksmith_atlas::CHUNK_SIZE,
    });
    let on_event = generation_events(progress);
    let mut summary = linksmith_atlas::generate_part(
        staged.path(),
        options,
        shard,
        Some(planned),
        &on_event,
        cancel,
    )?;
    publish(staged, linksmith_atlas::PART_MANIFEST, progress)?;
    summary.dir = PathBuf::from(out.to_string());
    Ok(summary)
}

/// Uploads a staged output (nothing for a local one), saying so.
pub(crate) fn publish(
    staged: linksmith_store::Staged,
    commit: &str,
    progress: &(dyn Fn(Progress) + Sync),
) -> anyhow::Result<()> {
    if staged.location().is_remote() {
        progress(Progress::Note(format!(
            "uploading to {}",
            staged.location()
        )));
    }
    let location = staged.location().to_string();
    staged
        .publish(commit)
        .with_context(|| format!("cannot publish {location}"))?;
    Ok(())
}

/// Local copies of `parts` (remote ones downloaded, each refused without `commit`).
pub(crate) fn fetch_all(
    parts: &[Location],
    commit: &str,
    progress: &(dyn Fn(Progress) + Sync),
) -> anyhow::Result<Vec<linksmith_store::Staged>> {
    let remote = parts.iter().filter(|p| p.is_remote()).count();
    if remote > 0 {
        progress(Progress::Note(format!(
            "downloading {remote} remote inputs"
        )));
    }
    parts
        .iter()
        .map(|part| {
            linksmith_store::fetch(part, commit, None)
                .with_context(|| format!("cannot fetch {part}"))
        })
        .collect()
}

/// Merges atlas parts into the atlas at `out` ([`linksmith_atlas::merge_parts`]: checksums
/// verified, the bytes of a single-process generation): a stage named "merge". Remote parts
/// are downloaded first; a remote `out` is merged locally and uploaded, `manifest.json` last.
pub fn merge_atlas_parts(
    out: &Location,
    parts: &[Location],
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<GenerateSummary> {
    let staged = linksmith_store::stage_output(out, None)?;
    let dir = staged.path().to_path_buf();
    note_if_locked(&dir, progress)?;
    let fetched = fetch_all(parts, linksmith_atlas::PART_MANIFEST, progress)?;
    let local: Vec<PathBuf> = fetched.iter().map(|f| f.path().to_path_buf()).collect();
    progress(Progress::Note(format!(
        "verifying the checksums of {} parts",
        parts.len()
    )));
    let started = std::cell::Cell::new(false);
    let total = RunningTotal::new(progress);
    let on_event = |event: linksmith_atlas::GenerateProgress| {
        if !started.replace(true) {
            progress(Progress::Stage {
                name: "merge".into(),
                total: event.total,
            });
        }
        total.reach(event.done);
    };
    let summary = linksmith_atlas::merge_parts(&dir, &local, &on_event, cancel)?;
    drop(fetched);
    publish(staged, linksmith_atlas::manifest::MANIFEST_FILE, progress)?;
    Ok(summary)
}

/// Rewrites the atlas in `source` in `layout` into the new directory `out`
/// ([`linksmith_atlas::convert_layout`]: the atlas generating it in that layout would have
/// written): a stage named "convert" over its shards.
pub fn convert_atlas(
    source: &Path,
    out: &Path,
    layout: linksmith_atlas::Layout,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<linksmith_atlas::ConvertSummary> {
    let atlas = open_atlas(source, false)?;
    note_if_locked(out, progress)?;
    progress(Progress::Stage {
        name: "convert".into(),
        total: atlas.shard_count(),
    });
    let total = RunningTotal::new(progress);
    let summary =
        linksmith_atlas::convert_layout(&atlas, out, layout, &|done, _| total.reach(done), cancel)?;
    Ok(summary)
}

/// Imports LINKS/LInK `.npy` arrays from `source` into a new atlas at `out`: a stage named
/// "import" over the source's rows.
pub fn import_links_atlas(
    source: &Path,
    out: &Path,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> linksmith_atlas::Result<ImportSummary> {
    // The row count is known only once the import has read the arrays' headers.
    let started = std::cell::Cell::new(false);
    let total = RunningTotal::new(progress);
    let on_block = |done: usize, rows: usize| {
        if !started.replace(true) {
            progress(Progress::Stage {
                name: "import".into(),
                total: rows,
            });
        }
        total.reach(done);
    };
    linksmith_atlas::import_links(source, out, &on_block, cancel)
}

/// Opens the atlas in `dir`, checking every shard file's checksum if `verify_checksums`
/// (which reads the whole atlas).
pub fn open_atlas(dir: &Path, verify_checksums: bool) -> anyhow::Result<Atlas> {
    Atlas::open_with(dir, OpenOptions { verify_checksums })
        .with_context(|| format!("cannot open the atlas in {}", dir.display()))
}

/// Mechanisms per split.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SplitCounts {
    /// In the training set.
    pub train: usize,
    /// In the validation set.
    pub validation: usize,
    /// Held out for testing.
    pub test: usize,
}

/// What `atlas info` shows: the manifest's figures and the split counts. Its `Display` is
/// the text form.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AtlasInfo {
    /// The atlas directory as given.
    pub dir: PathBuf,
    /// On-disk format version.
    pub format_version: u32,
    /// How curves are stored (`full` or `compact`).
    pub layout: linksmith_atlas::Layout,
    /// Mechanisms in the atlas.
    pub count: usize,
    /// Bytes of all shard files.
    pub bytes: u64,
    /// Shards.
    pub shards: usize,
    /// Whether every shard file's checksum was checked on opening.
    pub checksums_verified: bool,
    /// Generator settings, or the imported source.
    pub source: Source,
    /// Counts per joint number and generator counters.
    pub statistics: Statistics,
    /// Mechanisms per split.
    pub splits: SplitCounts,
}

/// Opens the atlas in `dir` (checksums checked if `verify_checksums`) and gathers its
/// [`AtlasInfo`].
pub fn atlas_info(dir: &Path, verify_checksums: bool) -> anyhow::Result<AtlasInfo> {
    let atlas = open_atlas(dir, verify_checksums)?;
    let manifest = atlas.manifest();
    let mut splits = SplitCounts::default();
    for i in 0..atlas.len() {
        *match atlas.split(i) {
            Split::Train => &mut splits.train,
            Split::Validation => &mut splits.validation,
            Split::Test => &mut splits.test,
        } += 1;
    }
    Ok(AtlasInfo {
        dir: dir.to_path_buf(),
        format_version: manifest.format_version,
        layout: manifest.layout,
        count: manifest.count,
        bytes: manifest.total_bytes(),
        shards: manifest.shards.len(),
        checksums_verified: verify_checksums,
        source: manifest.source.clone(),
        statistics: manifest.statistics.clone(),
        splits,
    })
}

impl fmt::Display for AtlasInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "atlas {}", self.dir.display())?;
        writeln!(
            f,
            "format version {} ({} layout), {} mechanisms in {} shards, {} on disk ({:.0} bytes each){}",
            self.format_version,
            self.layout,
            self.count,
            self.shards,
            human_bytes(self.bytes),
            self.bytes as f64 / self.count.max(1) as f64,
            if self.checksums_verified {
                ", checksums verified"
            } else {
                " (checksums not verified)"
            }
        )?;
        match &self.source {
            Source::Generated { options: o, .. } => writeln!(
                f,
                "generated: seed {}, joints {}..{}, {} position sets per topology, ground probability {}, margin {}, min size {}, circle tolerance {}, dedup {} (resolution {})",
                o.seed,
                o.joints.start(),
                o.joints.end(),
                o.positions_per_topology,
                o.ground_probability,
                o.margin,
                o.min_size,
                o.circle_tolerance,
                o.deduplicate,
                o.duplicate_resolution
            )?,
            Source::Imported {
                from,
                source_rows,
                skipped,
            } => writeln!(
                f,
                "imported from {from}: {source_rows} rows, skipped {skipped:?}"
            )?,
        }
        let s = &self.splits;
        writeln!(
            f,
            "split: {} train, {} validation, {} test",
            s.train, s.validation, s.test
        )?;
        f.write_str(&self.statistics.table())
    }
}

/// A size in kB, MB or GB (decimal), for summaries.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} kB", b / 1e3)
    }
}

/// One mechanism drawn by [`sample_atlas`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampledMechanism {
    /// Its index in the atlas.
    pub index: usize,
    /// Its split.
    pub split: Split,
    /// RMS radius of its target path before normalisation.
    pub path_scale: f64,
    /// The mechanism, named "atlas {index}" (serialised in the mechanism JSON form).
    #[serde(serialize_with = "mechanism_json")]
    pub mechanism: Mechanism,
}

fn mechanism_json<S: serde::Serializer>(m: &Mechanism, serializer: S) -> Result<S::Ok, S::Error> {
    m.spec().serialize(serializer)
}

/// `n` distinct mechanisms of `atlas` (all of them if it has fewer) chosen at random from
/// `seed`, in index order. The same seed gives the same mechanisms.
pub fn sample_atlas(atlas: &Atlas, n: usize, seed: u64) -> anyhow::Result<Vec<SampledMechanism>> {
    if atlas.is_empty() {
        anyhow::bail!("the atlas in {} is empty", atlas.dir().display());
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut indices =
        rand::seq::index::sample(&mut rng, atlas.len(), n.min(atlas.len())).into_vec();
    indices.sort_unstable();
    indices
        .into_iter()
        .map(|index| {
            let mechanism = atlas
                .try_mechanism(index)
                .with_context(|| format!("atlas {}", atlas.dir().display()))?
                .with_name(Some(format!("atlas {index}")));
            Ok(SampledMechanism {
                index,
                split: atlas.split(index),
                path_scale: atlas.curve_frame(index).scale,
                mechanism,
            })
        })
        .collect()
}

/// A text table of sampled mechanisms: index, joints, ground joints, split, path scale.
pub fn sample_table(samples: &[SampledMechanism]) -> String {
    let mut table = String::from("index  joints  ground  split       path scale\n");
    for s in samples {
        table.push_str(&format!(
            "{:>5}  {:>6}  {:>6}  {:<10}  {:.4}\n",
            s.index,
            s.mechanism.joint_count(),
            s.mechanism.ground().iter().filter(|g| **g).count(),
            format!("{:?}", s.split).to_lowercase(),
            s.path_scale
        ));
    }
    table
}

/// A picture grid of sampled mechanisms: each in its stored configuration with its target
/// path, labelled with index, joint count and split.
pub fn sample_grid_svg(samples: &[SampledMechanism]) -> String {
    let cells: Vec<linksmith_viz::MechanismCell> = samples
        .iter()
        .map(|s| {
            let label = format!(
                "#{} - {} joints - {:?}",
                s.index,
                s.mechanism.joint_count(),
                s.split
            );
            linksmith_viz::MechanismCell::traced(&s.mechanism, label)
        })
        .collect();
    linksmith_viz::mechanism_grid_svg(&cells)
}

/// The default atlas converted from the full-layout one an earlier version built beside it
/// (`atlas-default-v1-...`: the same mechanisms, so converting takes seconds where generating
/// takes a minute or more), its embedding indexes linked across (they are byte-identical);
/// `None` when there is none of the same options.
fn convert_earlier_default(
    dir: &Path,
    size: usize,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<Option<Atlas>> {
    let Some(name) = dir.file_name().and_then(|n| n.to_str()) else {
        return Ok(None);
    };
    let full = linksmith_atlas::Layout::Full;
    let current = format!("atlas-default-v{}-", linksmith_atlas::FORMAT_VERSION);
    let Some(rest) = name.strip_prefix(&current) else {
        return Ok(None);
    };
    let earlier = dir.with_file_name(format!("atlas-default-v{}-{rest}", full.format_version()));
    let Ok(source) = Atlas::open(&earlier) else {
        return Ok(None);
    };
    let wanted = default_atlas_options(size);
    let same = source.manifest().generate_options().is_some_and(|o| {
        *o == GenerateOptions {
            layout: full,
            ..wanted.clone()
        }
    });
    if !same || source.layout() != full {
        return Ok(None);
    }
    progress(Progress::Note(format!(
        "converting the earlier default atlas {} to the compact layout in {} (once)",
        earlier.display(),
        dir.display()
    )));
    match linksmith_atlas::convert_layout(&source, dir, wanted.layout, &|_, _| {}, cancel) {
        Ok(_) => {}
        Err(linksmith_atlas::Error::OutputExists { .. })
            if dir.join(linksmith_atlas::manifest::MANIFEST_FILE).exists() => {}
        Err(error) => {
            return Err(error).with_context(|| {
                format!(
                    "cannot convert {} into {}",
                    earlier.display(),
                    dir.display()
                )
            });
        }
    }
    link_indexes(&earlier, dir)?;
    open_verified(dir)
        .map(Some)
        .with_context(|| format!("cannot open the default atlas {}", dir.display()))
}

/// Links (or copies) every complete embedding index directory of `from` into `to`.
fn link_indexes(from: &Path, to: &Path) -> anyhow::Result<()> {
    let entries =
        std::fs::read_dir(from).with_context(|| format!("cannot list {}", from.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let source = entry.path();
        let complete = source.join(linksmith_learn::index::HEADER_FILE).exists();
        if !name.to_string_lossy().starts_with("embeddings-")
            || !complete
            || to.join(&name).exists()
        {
            continue;
        }
        // Into a temporary directory renamed into place: a reader sees all of it or none.
        let temp = to.join(format!(".tmp-{}", name.to_string_lossy()));
        let _ = std::fs::remove_dir_all(&temp);
        std::fs::create_dir_all(&temp)
            .with_context(|| format!("cannot create {}", temp.display()))?;
        for file in std::fs::read_dir(&source)?.flatten() {
            let target = temp.join(file.file_name());
            if std::fs::hard_link(file.path(), &target).is_err() {
                std::fs::copy(file.path(), &target)
                    .with_context(|| format!("cannot copy {}", file.path().display()))?;
            }
        }
        std::fs::rename(&temp, to.join(&name))
            .with_context(|| format!("cannot move {} into place", temp.display()))?;
    }
    Ok(())
}

/// Opens `dir`, or the default atlas ([`linksmith_atlas::default_atlas_dir`]), building it
/// with `size` mechanisms if it is not there yet (progress as a stage named "atlas").
///
/// Every shard file's checksum is verified on opening (about a second for the default
/// atlas of a million mechanisms, warm): a damaged atlas is an error naming the file, never
/// a panic in the middle of synthesis or, worse, different solutions.
pub fn open_or_build_default_atlas(
    dir: Option<&Path>,
    size: usize,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<Atlas> {
    if let Some(dir) = dir {
        return open_verified(dir).with_context(|| format!("cannot open atlas {}", dir.display()));
    }
    open_or_build_default_at(
        &linksmith_atlas::default_atlas_dir(),
        size,
        progress,
        cancel,
    )
}

/// [`open_or_build_default_atlas`] with the default atlas at `dir`.
fn open_or_build_default_at(
    dir: &Path,
    size: usize,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<Atlas> {
    let dir = dir.to_path_buf();
    if dir.join("manifest.json").exists() {
        return open_verified(&dir)
            .with_context(|| format!("cannot open the default atlas {}", dir.display()));
    }
    if let Some(converted) = convert_earlier_default(&dir, size, progress, cancel)? {
        return Ok(converted);
    }
    progress(Progress::Note(format!(
        "building the default atlas ({size} mechanisms) in {} (once)",
        dir.display()
    )));
    match generate_atlas(&dir, &default_atlas_options(size), progress, cancel) {
        Ok(_) => {}
        // Another process built it while this one waited for the directory's lock.
        Err(linksmith_atlas::Error::OutputExists { .. }) if dir.join("manifest.json").exists() => {
            progress(Progress::Note(format!(
                "the default atlas in {} was built by another run meanwhile",
                dir.display()
            )));
        }
        Err(error) => {
            return Err(error)
                .with_context(|| format!("cannot build the default atlas in {}", dir.display()));
        }
    }
    open_verified(&dir).with_context(|| format!("cannot open the default atlas {}", dir.display()))
}

/// Opens an atlas with every shard file's checksum checked.
fn open_verified(dir: &Path) -> linksmith_atlas::Result<Atlas> {
    Atlas::open_with(
        dir,
        OpenOptions {
            verify_checksums: true,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn joint_ranges_parse_and_print() {
        let parse = |text: &str| text.parse::<JointRange>().map(|r| r.0);
        assert_eq!(parse("8..20"), Ok(8..=20));
        assert_eq!(parse("5..=12"), Ok(5..=12));
        assert_eq!(parse(" 9 "), Ok(9..=9));
        assert!(parse("2..30").is_err() && parse("12..8").is_err() && parse("x").is_err());
        let default = JointRange(default_atlas_options(0).joints);
        assert_eq!(default.to_string(), "5..20");
        assert_eq!(default.to_string().parse::<JointRange>(), Ok(default));
    }

    #[test]
    fn an_earlier_full_default_atlas_is_converted_not_regenerated() {
        let temp = tempfile::tempdir().unwrap();
        let no = AtomicBool::new(false);
        let name = |version: u32| {
            format!(
                "atlas-default-v{version}-r{}",
                linksmith_atlas::GENERATOR_REVISION
            )
        };
        let earlier = temp.path().join(name(1));
        let full = GenerateOptions {
            layout: linksmith_atlas::Layout::Full,
            ..default_atlas_options(2000)
        };
        linksmith_atlas::generate(&earlier, &full, &|_| {}, &no).unwrap();
        let index = earlier.join("embeddings-0123-curves");
        std::fs::create_dir_all(&index).unwrap();
        std::fs::write(index.join("index.json"), b"{}").unwrap();
        std::fs::write(index.join("embeddings.bin"), b"rows").unwrap();
        let events = Mutex::new(Vec::new());
        let record = |event: Progress| events.lock().unwrap().push(event);
        let dir = temp.path().join(name(linksmith_atlas::FORMAT_VERSION));
        let atlas = open_or_build_default_at(&dir, 2000, &record, &no).unwrap();
        assert_eq!(atlas.layout(), linksmith_atlas::Layout::Compact);
        assert_eq!(atlas.len(), 2000);
        let notes: Vec<String> = events
            .into_inner()
            .unwrap()
            .into_iter()
            .filter_map(|e| match e {
                Progress::Note(n) => Some(n),
                _ => None,
            })
            .collect();
        assert!(notes.iter().any(|n| n.contains("converting")), "{notes:?}");
        assert!(!notes.iter().any(|n| n.contains("building")), "{notes:?}");
        assert_eq!(
            std::fs::read(dir.join("embeddings-0123-curves").join("embeddings.bin")).unwrap(),
            b"rows"
        );
        // The same as building it compact from scratch.
        let fresh = temp.path().join("fresh");
        linksmith_atlas::generate(&fresh, &default_atlas_options(2000), &|_| {}, &no).unwrap();
        assert_eq!(
            std::fs::read(fresh.join("manifest.json")).unwrap(),
            std::fs::read(dir.join("manifest.json")).unwrap()
        );
        // Another size is not the earlier atlas: it is generated.
        let other = temp
            .path()
            .join("x")
            .join(name(linksmith_atlas::FORMAT_VERSION));
        assert!(
            convert_earlier_default(&other, 2000, &|_| {}, &no)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn generate_info_and_sample() {
        let temp = tempfile::tempdir().unwrap();
        let dir = temp.path().join("atlas");
        let events = Mutex::new(Vec::new());
        let record = |event: Progress| events.lock().unwrap().push(event);
        let options = GenerateOptions {
            count: 40,
            seed: 1,
            joints: 5..=8,
            ..Default::default()
        };
        let summary = generate_atlas(&dir, &options, &record, &AtomicBool::new(false)).unwrap();
        assert_eq!(summary.count, 40);
        let events = events.into_inner().unwrap();
        assert_eq!(
            events[0],
            Progress::Stage {
                name: "atlas".into(),
                total: 40
            }
        );
        let advanced: usize = events
            .iter()
            .map(|e| if let Progress::Advance(n) = e { *n } else { 0 })
            .sum();
        assert_eq!(advanced, 40);

        let info = atlas_info(&dir, true).unwrap();
        assert_eq!(info.count, 40);
        let s = info.splits;
        assert_eq!(s.train + s.validation + s.test, 40);
        assert!(info.to_string().contains("40 mechanisms in 1 shards"));

        let atlas = open_atlas(&dir, false).unwrap();
        let samples = sample_atlas(&atlas, 5, 3).unwrap();
        assert_eq!(samples.len(), 5);
        assert!(samples.windows(2).all(|w| w[0].index < w[1].index));
        assert_eq!(sample_atlas(&atlas, 5, 3).unwrap(), samples);
        let first = &samples[0];
        let name = format!("atlas {}", first.index);
        assert_eq!(first.mechanism.spec().name.as_deref(), Some(name.as_str()));
        let json = serde_json::to_value(first).unwrap();
        assert_eq!(json["mechanism"], first.mechanism.to_json_value());
        assert_eq!(sample_atlas(&atlas, 100, 0).unwrap().len(), 40);
        let svg = sample_grid_svg(&samples);
        assert_eq!(svg.matches("<path").count(), 5);
    }
}
