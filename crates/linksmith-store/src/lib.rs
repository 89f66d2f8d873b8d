//! Where a job's inputs and outputs live: a local directory, or a directory-like prefix in an
//! object store (`s3://bucket/prefix`, `gs://bucket/prefix`, `file:///absolute/path`) through
//! the `object_store` crate: Cargo feature `object-store` for `file://`, `cloud` for S3 and
//! Google Cloud Storage as well.
//!
//! Work always happens in a local directory (atlases and indexes are memory-mapped), so a
//! remote location is *staged*: an output is written into a local temporary directory and
//! [`Staged::publish`]ed, an input is downloaded into one ([`fetch`]). Publishing uploads
//! every file as one multipart upload (complete or nothing: an interrupted upload leaves no
//! object) and the directory's commit file (`part.json`, `index.json`, `manifest.json`)
//! last, so a reader that finds the commit file finds every other file complete; [`fetch`]
//! refuses a prefix without its commit file. Credentials come from the environment the
//! object store's own way (`AWS_*`, `GOOGLE_*` variables).
//!
//! Owns nothing of the pipeline: the facade calls it around the jobs it already runs.

#![deny(missing_docs)]

use std::path::{Path, PathBuf};

#[cfg(feature = "object-store")]
mod remote;

/// Errors of staging and transfers. Messages name the URL or file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A URL of a scheme this build does not handle.
    #[error("{url}: {message}")]
    Unsupported {
        /// The location as given.
        url: String,
        /// What would work.
        message: String,
    },
    /// A remote directory without its commit file.
    #[error("{url}: incomplete (no {commit}): it was not published, or is still being published")]
    Incomplete {
        /// The location.
        url: String,
        /// The commit file looked for.
        commit: String,
    },
    /// A transfer failed.
    #[error("{url}: {message}")]
    Transfer {
        /// The object or prefix.
        url: String,
        /// The object store's error.
        message: String,
    },
    /// A local file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// URL schemes [`Location::parse`] recognises as remote.
pub const SCHEMES: [&str; 3] = ["s3", "gs", "file"];

/// A local path or an object-store URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A local directory or file.
    Local(PathBuf),
    /// An object-store URL (`s3://`, `gs://`, `file://`), without a trailing slash.
    Remote(String),
}

impl Location {
    /// `s3://...`, `gs://...` and `file://...` are remote; another `scheme://` is an error
    /// naming the supported ones; anything else is a local path.
    pub fn parse(text: &str) -> Result<Location> {
        match text.split_once("://") {
            Some((scheme, rest)) if SCHEMES.contains(&scheme) => {
                if rest.trim_matches('/').is_empty() {
                    return Err(Error::Unsupported {
                        url: text.into(),
                        message: "names no bucket or path".into(),
                    });
                }
                Ok(Location::Remote(text.trim_end_matches('/').to_string()))
            }
            Some((scheme, _))
                if !scheme.is_empty() && scheme.chars().all(|c| c.is_ascii_alphanumeric()) =>
            {
                Err(Error::Unsupported {
                    url: text.into(),
                    message: format!(
                        "unknown scheme {scheme:?}: use a local path or s3://, gs://, file://"
                    ),
                })
            }
            _ => Ok(Location::Local(PathBuf::from(text))),
        }
    }

    /// Whether it is an object-store URL.
    pub fn is_remote(&self) -> bool {
        matches!(self, Location::Remote(_))
    }

    /// The local path, if local.
    pub fn local(&self) -> Option<&Path> {
        match self {
            Location::Local(path) => Some(path),
            Location::Remote(_) => None,
        }
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::Local(path) => write!(f, "{}", path.display()),
            Location::Remote(url) => f.write_str(url),
        }
    }
}

impl std::str::FromStr for Location {
    type Err = Error;
    fn from_str(text: &str) -> Result<Location> {
        Location::parse(text)
    }
}

/// A local directory standing for a location: the location itself when it is local, else a
/// temporary directory (removed on drop) that [`Staged::publish`] uploads, or that
/// [`fetch`] filled.
#[derive(Debug)]
pub struct Staged {
    location: Location,
    path: PathBuf,
    _temp: Option<tempfile::TempDir>,
}

impl Staged {
    fn local(path: &Path) -> Staged {
        Staged {
            location: Location::Local(path.to_path_buf()),
            path: path.to_path_buf(),
            _temp: None,
        }
    }

    /// The local directory to read or write.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The location it stands for.
    pub fn location(&self) -> &Location {
        &self.location
    }

    /// Uploads the staged directory to its remote location, the `commit` file last (nothing
    /// to do for a local location). Returns the bytes uploaded.
    pub fn publish(self, commit: &str) -> Result<u64> {
        match &self.location {
            Location::Local(_) => Ok(0),
            Location::Remote(url) => upload_dir(&self.path, url, commit),
        }
    }
}

/// A local directory for the output `location`: itself when local, else a fresh temporary
/// directory under `work` (default: the system's temporary directory) to publish. Its path
/// inside the temporary directory is `out`, which does not exist yet (jobs create their
/// output directory themselves). A remote location is probed first (one listing), so a
/// missing bucket or refused credentials fail before the job's work, not after it.
pub fn stage_output(location: &Location, work: Option<&Path>) -> Result<Staged> {
    match location {
        Location::Local(path) => Ok(Staged::local(path)),
        Location::Remote(url) => {
            require_remote_support(url)?;
            probe(url)?;
            let temp = temp_dir(work)?;
            Ok(Staged {
                location: location.clone(),
                path: temp.path().join("out"),
                _temp: Some(temp),
            })
        }
    }
}

/// A local copy of the input directory `location`: itself when local; else downloaded into
/// a temporary directory under `work`, refused without its `commit` file.
pub fn fetch(location: &Location, commit: &str, work: Option<&Path>) -> Result<Staged> {
    match location {
        Location::Local(path) => Ok(Staged::local(path)),
        Location::Remote(url) => {
            require_remote_support(url)?;
            let temp = temp_dir(work)?;
            let path = temp.path().join("in");
            download_dir(url, &path, commit)?;
            Ok(Staged {
                location: location.clone(),
                path,
                _temp: Some(temp),
            })
        }
    }
}

/// The bytes of one file or object.
pub fn read(location: &Location) -> Result<Vec<u8>> {
    match location {
        Location::Local(path) => std::fs::read(path).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        }),
        Location::Remote(url) => read_object(url),
    }
}

fn temp_dir(work: Option<&Path>) -> Result<tempfile::TempDir> {
    let parent = work.map_or_else(std::env::temp_dir, Path::to_path_buf);
    std::fs::create_dir_all(&parent).map_err(|source| Error::Io {
        path: parent.clone(),
        source,
    })?;
    tempfile::Builder::new()
        .prefix(".linksmith-stage-")
        .tempdir_in(&parent)
        .map_err(|source| Error::Io {
            path: parent,
            source,
        })
}

fn require_remote_support(url: &str) -> Result<()> {
    let cloud = url.starts_with("s3://") || url.starts_with("gs://");
    if cloud && !cfg!(feature = "cloud") {
        return Err(Error::Unsupported {
            url: url.into(),
            message: "this build has no S3 or Google Cloud Storage support: build with `--features cloud`, or use a local path or a file:// URL".into(),
        });
    }
    if !cfg!(feature = "object-store") {
        return Err(Error::Unsupported {
            url: url.into(),
            message: "this build has no object-store support: build with `--features object-store` (file://) or `--features cloud` (s3://, gs://), or use a local path".into(),
        });
    }
    Ok(())
}

#[cfg(feature = "object-store")]
fn probe(url: &str) -> Result<()> {
    remote::probe(url)
}

#[cfg(feature = "object-store")]
fn upload_dir(local: &Path, url: &str, commit: &str) -> Result<u64> {
    remote::upload_dir(local, url, commit)
}

#[cfg(feature = "object-store")]
fn download_dir(url: &str, local: &Path, commit: &str) -> Result<u64> {
    remote::download_dir(url, local, commit)
}

#[cfg(feature = "object-store")]
fn read_object(url: &str) -> Result<Vec<u8>> {
    remote::read_object(url)
}

#[cfg(not(feature = "object-store"))]
fn probe(url: &str) -> Result<()> {
    require_remote_support(url)
}

#[cfg(not(feature = "object-store"))]
fn upload_dir(_: &Path, url: &str, _: &str) -> Result<u64> {
    require_remote_support(url).map(|_| 0)
}

#[cfg(not(feature = "object-store"))]
fn download_dir(url: &str, _: &Path, _: &str) -> Result<u64> {
    require_remote_support(url).map(|_| 0)
}

#[cfg(not(feature = "object-store"))]
fn read_object(url: &str) -> Result<Vec<u8>> {
    require_remote_support(url).map(|_| Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_parse_by_scheme() {
        assert_eq!(
            Location::parse("s3://bucket/run/part-1/").unwrap(),
            Location::Remote("s3://bucket/run/part-1".into())
        );
        assert!(Location::parse("gs://b/x").unwrap().is_remote());
        assert!(Location::parse("file:///tmp/x").unwrap().is_remote());
        assert_eq!(
            Location::parse("parts/3").unwrap(),
            Location::Local("parts/3".into())
        );
        assert_eq!(
            Location::parse("C:/x").unwrap(),
            Location::Local("C:/x".into())
        );
        let error = Location::parse("ftp://host/x").unwrap_err().to_string();
        assert!(error.contains("ftp") && error.contains("s3://"), "{error}");
        let error = Location::parse("s3://").unwrap_err().to_string();
        assert!(error.contains("no bucket"), "{error}");
    }

    #[test]
    fn local_locations_stage_as_themselves() {
        let location = Location::parse("some/dir").unwrap();
        let staged = stage_output(&location, None).unwrap();
        assert_eq!(staged.path(), Path::new("some/dir"));
        assert_eq!(staged.publish("x.json").unwrap(), 0);
    }

    #[cfg(not(feature = "cloud"))]
    #[test]
    fn urls_need_the_features() {
        let location = Location::parse("s3://bucket/x").unwrap();
        let error = stage_output(&location, None).unwrap_err().to_string();
        assert!(error.contains("--features cloud"), "{error}");
        let error = read(&location).unwrap_err().to_string();
        assert!(error.contains("s3://bucket/x"), "{error}");
        if !cfg!(feature = "object-store") {
            let location = Location::parse("file:///tmp/x").unwrap();
            let error = stage_output(&location, None).unwrap_err().to_string();
            assert!(error.contains("--features object-store"), "{error}");
        }
    }
}
