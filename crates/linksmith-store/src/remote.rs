//! Transfers through `object_store` (feature `object-store`): one current-thread Tokio
//! runtime per call, multipart uploads, listings and streamed downloads.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use futures_util::StreamExt;
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, WriteMultipart};

use crate::{Error, Result};

/// Bytes per uploaded part (S3 wants at least 5 MiB for every part but the last).
const PART_BYTES: usize = 16 << 20;
/// Parts in flight per upload.
const PARTS_IN_FLIGHT: usize = 4;

fn transfer(url: &str, error: impl std::fmt::Display) -> Error {
    Error::Transfer {
        url: url.into(),
        message: error.to_string(),
    }
}

fn io(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The store and the prefix a URL names; the store's options come from `AWS_*` and
/// `GOOGLE_*` environment variables.
fn open(url: &str) -> Result<(Box<dyn ObjectStore>, ObjectPath)> {
    let parsed = url::Url::parse(url).map_err(|e| transfer(url, e))?;
    let options = std::env::vars().filter_map(|(key, value)| {
        let key = key.to_ascii_lowercase();
        (key.starts_with("aws_") || key.starts_with("google_")).then_some((key, value))
    });
    object_store::parse_url_opts(&parsed, options).map_err(|e| transfer(url, e))
}

fn runtime(url: &str) -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| transfer(url, e))
}

/// Every file under `dir`, as paths relative to it, sorted.
fn files_under(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut pending = vec![PathBuf::new()];
    while let Some(relative) = pending.pop() {
        let here = dir.join(&relative);
        for entry in std::fs::read_dir(&here).map_err(|e| io(&here, e))? {
            let entry = entry.map_err(|e| io(&here, e))?;
            let kind = entry.file_type().map_err(|e| io(&entry.path(), e))?;
            let name = relative.join(entry.file_name());
            if kind.is_dir() {
                pending.push(name);
            } else if kind.is_file() {
                out.push(name);
            }
        }
    }
    out.sort();
    Ok(out)
}

fn object_path(prefix: &ObjectPath, relative: &Path, url: &str) -> Result<ObjectPath> {
    let mut path = prefix.clone();
    for part in relative.components() {
        let part = part
            .as_os_str()
            .to_str()
            .ok_or_else(|| transfer(url, format!("{} is not UTF-8", relative.display())))?;
        path = path.clone().join(part);
    }
    Ok(path)
}

/// Lists at most one object under `url`: the store answers, the bucket exists and the
/// credentials may list it. Checked before a job spends its time on an output it could not
/// upload (it does not prove write access).
pub(crate) fn probe(url: &str) -> Result<()> {
    let (store, prefix) = open(url)?;
    runtime(url)?.block_on(async {
        match store.list(Some(&prefix)).next().await {
            Some(Err(e)) => Err(transfer(url, e)),
            _ => Ok(()),
        }
    })
}

pub(crate) fn upload_dir(local: &Path, url: &str, commit: &str) -> Result<u64> {
    let (store, prefix) = open(url)?;
    let mut files = files_under(local)?;
    if !files.iter().any(|f| f == Path::new(commit)) {
        return Err(transfer(
            url,
            format!("{} has no {commit} to publish last", local.display()),
        ));
    }
    // The commit file last: a reader that sees it sees everything else complete.
    files.sort_by_key(|f| f == Path::new(commit));
    let runtime = runtime(url)?;
    let mut bytes = 0u64;
    for relative in files {
        let source = local.join(&relative);
        let target = object_path(&prefix, &relative, url)?;
        let object_url = format!("{url}/{}", relative.display());
        bytes += runtime.block_on(upload_file(store.as_ref(), &source, &target, &object_url))?;
    }
    Ok(bytes)
}

/// One multipart upload: every part or nothing (aborted on any error).
async fn upload_file(
    store: &dyn ObjectStore,
    source: &Path,
    target: &ObjectPath,
    url: &str,
) -> Result<u64> {
    let mut file = std::fs::File::open(source).map_err(|e| io(source, e))?;
    let upload = store
        .put_multipart(target)
        .await
        .map_err(|e| transfer(url, e))?;
    let mut writer = WriteMultipart::new_with_chunk_size(upload, PART_BYTES);
    let mut buffer = vec![0u8; PART_BYTES];
    let mut total = 0u64;
    loop {
        let read = match file.read(&mut buffer) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) => {
                let _ = writer.abort().await;
                return Err(io(source, e));
            }
        };
        if let Err(e) = writer.wait_for_capacity(PARTS_IN_FLIGHT).await {
            let _ = writer.abort().await;
            return Err(transfer(url, e));
        }
        writer.write(&buffer[..read]);
        total += read as u64;
    }
    writer.finish().await.map_err(|e| transfer(url, e))?;
    Ok(total)
}

pub(crate) fn download_dir(url: &str, local: &Path, commit: &str) -> Result<u64> {
    let (store, prefix) = open(url)?;
    let runtime = runtime(url)?;
    let listed: Vec<object_store::ObjectMeta> = runtime.block_on(async {
        let mut stream = store.list(Some(&prefix));
        let mut out = Vec::new();
        while let Some(meta) = stream.next().await {
            out.push(meta.map_err(|e| transfer(url, e))?);
        }
        Ok::<_, Error>(out)
    })?;
    let mut objects: Vec<(PathBuf, ObjectPath)> = listed
        .into_iter()
        .filter_map(|meta| {
            let parts: Vec<String> = meta
                .location
                .prefix_match(&prefix)?
                .map(|p| p.as_ref().to_string())
                .collect();
            (!parts.is_empty()).then(|| (parts.iter().collect::<PathBuf>(), meta.location))
        })
        .collect();
    if !objects
        .iter()
        .any(|(relative, _)| relative == Path::new(commit))
    {
        return Err(Error::Incomplete {
            url: url.into(),
            commit: commit.into(),
        });
    }
    objects.sort_by(|a, b| {
        (a.0 == Path::new(commit))
            .cmp(&(b.0 == Path::new(commit)))
            .then(a.0.cmp(&b.0))
    });
    let mut bytes = 0u64;
    for (relative, location) in objects {
        let target = local.join(&relative);
        let object_url = format!("{url}/{}", relative.display());
        bytes += runtime.block_on(download_file(
            store.as_ref(),
            &location,
            &target,
            &object_url,
        ))?;
    }
    Ok(bytes)
}

/// Streams one object into a temporary file beside `target`, renamed when complete.
async fn download_file(
    store: &dyn ObjectStore,
    location: &ObjectPath,
    target: &Path,
    url: &str,
) -> Result<u64> {
    let parent = target.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
    let mut temp = tempfile::NamedTempFile::new_in(parent).map_err(|e| io(parent, e))?;
    let mut stream = store
        .get(location)
        .await
        .map_err(|e| transfer(url, e))?
        .into_stream();
    let mut total = 0u64;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| transfer(url, e))?;
        temp.write_all(&chunk).map_err(|e| io(target, e))?;
        total += chunk.len() as u64;
    }
    temp.as_file().sync_all().map_err(|e| io(target, e))?;
    temp.persist(target).map_err(|e| io(target, e.error))?;
    Ok(total)
}

pub(crate) fn read_object(url: &str) -> Result<Vec<u8>> {
    let (store, path) = open(url)?;
    runtime(url)?.block_on(async {
        let result = store.get(&path).await.map_err(|e| transfer(url, e))?;
        let bytes = result.bytes().await.map_err(|e| transfer(url, e))?;
        Ok(bytes.to_vec())
    })
}

#[cfg(test)]
mod tests {
    use crate::{Location, fetch, read, stage_output};

    #[test]
    fn a_directory_published_to_a_file_url_comes_back_the_same() {
        let work = tempfile::tempdir().unwrap();
        let url = format!("file://{}/bucket/run/part-1", work.path().display());
        let location = Location::parse(&url).unwrap();
        let staged = stage_output(&location, Some(work.path())).unwrap();
        let dir = staged.path().to_path_buf();
        std::fs::create_dir_all(dir.join("rows")).unwrap();
        let big: Vec<u8> = (0..(40u32 << 20) / 4)
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(dir.join("rows").join("big.npy"), &big).unwrap();
        std::fs::write(dir.join("part.json"), b"{}").unwrap();
        // Not fetchable before it is published.
        let error = fetch(&location, "part.json", Some(work.path())).unwrap_err();
        assert!(error.to_string().contains("incomplete"), "{error}");
        assert_eq!(staged.publish("part.json").unwrap(), big.len() as u64 + 2);
        assert!(!dir.exists(), "the staging directory is removed");
        let fetched = fetch(&location, "part.json", Some(work.path())).unwrap();
        assert_eq!(
            std::fs::read(fetched.path().join("rows").join("big.npy")).unwrap(),
            big
        );
        let object = Location::parse(&format!("{url}/part.json")).unwrap();
        assert_eq!(read(&object).unwrap(), b"{}");
        // A commit file that is not there is refused before anything is uploaded.
        let other = Location::parse(&format!("{url}-2")).unwrap();
        let staged = stage_output(&other, Some(work.path())).unwrap();
        std::fs::create_dir_all(staged.path()).unwrap();
        std::fs::write(staged.path().join("a"), b"x").unwrap();
        let error = staged.publish("part.json").unwrap_err();
        assert!(error.to_string().contains("no part.json"), "{error}");
        let missing = Location::parse(&format!("{url}-3/x.json")).unwrap();
        assert!(read(&missing).is_err());
    }
}
