//! S3, GCS, Azure and `file://` remotes through the `object_store` crate, in the same layout
//! (`<prefix>/cas/<hex>`, `<prefix>/ac/<hex>`).
//!
//! Each provider's builder reads its usual environment (`AWS_ACCESS_KEY_ID`, `AWS_REGION`,
//! `AWS_ENDPOINT` for an S3-compatible server, `AWS_ALLOW_HTTP`, web identity and instance
//! metadata; `GOOGLE_APPLICATION_CREDENTIALS`; `AZURE_STORAGE_ACCOUNT_NAME`, ...). For S3 the
//! shared files `~/.aws/credentials` and `~/.aws/config` (profile `AWS_PROFILE`, else
//! `default`) fill in keys and region that the environment does not set ([`AwsProfile`]). Timeouts and bounded retries with backoff come from
//! [`Settings`]. Errors are classified by what `object_store` reports: not found, permission
//! denied or unauthenticated (→ [`RemoteError::Forbidden`]), a transport failure anywhere in
//! the error's causes (→ [`RemoteError::Unreachable`]), anything else.

use crate::bounded::{Bounds, Download};
use crate::runtime::runtime;
use crate::{OpenError, Settings, scrub};
use engine::base::url::{redact_url, unparsable_url};
use engine::remote::{RemoteCache, RemoteError, RemoteKey};
use object_store::path::Path as StorePath;
use object_store::prefix::PrefixStore;
use object_store::{BackoffConfig, ClientConfigKey, ObjectStore, ObjectStoreExt, RetryConfig};
use std::sync::Arc;

/// A remote cache in an object store.
pub struct ObjectCache {
    store: Arc<dyn ObjectStore>,
    shown: String,
    settings: Settings,
}

impl ObjectCache {
    pub fn new(url: &str, settings: Settings) -> Result<ObjectCache, OpenError> {
        crate::runtime::install_crypto();
        let shown = redact_url(url);
        let invalid = |message: String| OpenError::Invalid {
            url: shown.clone(),
            message: scrub(&message),
        };
        let parsed = url::Url::parse(url).map_err(|e| OpenError::Invalid {
            // Where the parser stopped is unknown: nothing past the scheme is echoed.
            url: unparsable_url(url),
            message: format!("not a URL: {e}"),
        })?;
        if parsed.query().is_some() || parsed.password().is_some() {
            return Err(invalid(
                "credentials and options come from the environment (AWS_*, GOOGLE_*, AZURE_*), \
                 not from the URL"
                    .into(),
            ));
        }
        let retry = RetryConfig {
            backoff: BackoffConfig {
                init_backoff: settings.backoff,
                max_backoff: std::time::Duration::from_secs(5),
                base: 2.0,
            },
            max_retries: settings.retries as usize,
            retry_timeout: settings.timeout * (settings.retries + 1) * 2,
        };
        let timeout = format!("{}ms", settings.timeout.as_millis());
        // The request timeout bounds a whole transfer: the deadline (downloads are also held
        // to the minimum rate and the size cap, see `get_into`).
        let total = format!("{}ms", settings.deadline.as_millis());
        let scheme = parsed.scheme().to_ascii_lowercase();
        let prefix = parsed.path().trim_matches('/').to_string();
        let store: Arc<dyn ObjectStore> = match scheme.as_str() {
            "file" => {
                let dir = parsed.to_file_path().map_err(|_| {
                    invalid("a file:// URL names an absolute local directory".into())
                })?;
                std::fs::create_dir_all(&dir)
                    .map_err(|e| invalid(format!("cannot create {}: {e}", dir.display())))?;
                let fs = object_store::local::LocalFileSystem::new_with_prefix(&dir)
                    .map_err(|e| invalid(e.to_string()))?;
                return Ok(ObjectCache {
                    store: Arc::new(fs),
                    shown,
                    settings,
                });
            }
            "s3" | "s3a" => {
                use object_store::aws::{AmazonS3Builder, AmazonS3ConfigKey as K};
                let mut b = AmazonS3Builder::from_env();
                let env_set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
                let profile = AwsProfile::from_files();
                if !env_set("AWS_ACCESS_KEY_ID")
                    && let (Some(id), Some(secret)) = (profile.key_id, profile.secret)
                {
                    b = b.with_access_key_id(id).with_secret_access_key(secret);
                    if let Some(t) = profile.token {
                        b = b.with_token(t);
                    }
                }
                if !env_set("AWS_REGION")
                    && !env_set("AWS_DEFAULT_REGION")
                    && let Some(r) = profile.region
                {
                    b = b.with_region(r);
                }
                let s = b
                    .with_url(url)
                    .with_retry(retry)
                    .with_config(K::Client(ClientConfigKey::ConnectTimeout), &timeout)
                    .with_config(K::Client(ClientConfigKey::Timeout), &total)
                    .build()
                    .map_err(|e| invalid(e.to_string()))?;
                Arc::new(s)
            }
            "gs" => {
                use object_store::gcp::{GoogleCloudStorageBuilder, GoogleConfigKey as K};
                let s = GoogleCloudStorageBuilder::from_env()
                    .with_url(url)
                    .with_retry(retry)
                    .with_config(K::Client(ClientConfigKey::ConnectTimeout), &timeout)
                    .with_config(K::Client(ClientConfigKey::Timeout), &total)
                    .build()
                    .map_err(|e| invalid(e.to_string()))?;
                Arc::new(s)
            }
            _ => {
                use object_store::azure::{AzureConfigKey as K, MicrosoftAzureBuilder};
                let s = MicrosoftAzureBuilder::from_env()
                    .with_url(url)
                    .with_retry(retry)
                    .with_config(K::Client(ClientConfigKey::ConnectTimeout), &timeout)
                    .with_config(K::Client(ClientConfigKey::Timeout), &total)
                    .build()
                    .map_err(|e| invalid(e.to_string()))?;
                Arc::new(s)
            }
        };
        // Azure's abfs URLs carry the container in the user part and the path after it; for
        // the others the path below the bucket is the prefix.
        let store: Arc<dyn ObjectStore> = if prefix.is_empty() || scheme.starts_with("abfs") {
            store
        } else {
            Arc::new(PrefixStore::new(store, StorePath::from(prefix)))
        };
        Ok(ObjectCache {
            store,
            shown,
            settings,
        })
    }

    fn classify(&self, op: &str, key: &RemoteKey, e: object_store::Error) -> RemoteError {
        let what = format!("{op} {}/{}", self.shown.trim_end_matches('/'), key.short());
        match &e {
            object_store::Error::PermissionDenied { .. }
            | object_store::Error::Unauthenticated { .. } => {
                return RemoteError::Forbidden(scrub(&format!(
                    "{what}: {e} (check the credentials in the environment; a read-only \
                     remote refuses uploads)"
                )));
            }
            _ => {}
        }
        let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(&e);
        while let Some(c) = cause {
            if c.downcast_ref::<object_store::client::HttpError>()
                .is_some()
            {
                return RemoteError::Unreachable(scrub(&format!("{what}: {e}")));
            }
            if let Some(io) = c.downcast_ref::<std::io::Error>()
                && matches!(
                    io.kind(),
                    std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem
                )
            {
                return RemoteError::Forbidden(scrub(&format!("{what}: {e}")));
            }
            cause = c.source();
        }
        RemoteError::Other(scrub(&format!("{what}: {e}")))
    }
}

impl RemoteCache for ObjectCache {
    fn url(&self) -> &str {
        &self.shown
    }

    fn get(&self, key: &RemoteKey) -> Result<Option<Vec<u8>>, RemoteError> {
        let mut bytes = Vec::new();
        Ok(self.get_into(key, &mut bytes)?.map(|_| bytes))
    }

    /// Streams the object into `sink` within the bounds of [`Download`]: the size the store
    /// reports is checked first, then every chunk; the deadline covers the whole request.
    fn get_into(
        &self,
        key: &RemoteKey,
        sink: &mut dyn std::io::Write,
    ) -> Result<Option<u64>, RemoteError> {
        let rt = runtime().map_err(RemoteError::Other)?;
        let path = StorePath::from(key.path());
        let what = format!("GET {}/{}", self.shown.trim_end_matches('/'), key.short());
        let bounds = Bounds::of(&self.settings, matches!(key, RemoteKey::Object(_)));
        let mut dl = Download::new(bounds, &what);
        let stream = async {
            let got = match self.store.get(&path).await {
                Ok(g) => g,
                Err(object_store::Error::NotFound { .. }) => return Ok(None),
                Err(e) => return Err(self.classify("GET", key, e)),
            };
            dl.announce(Some(got.meta.size))?;
            let mut chunks = got.into_stream();
            loop {
                let next = std::future::poll_fn(|cx| chunks.as_mut().poll_next(cx));
                match tokio::time::timeout(dl.patience(), next).await {
                    Err(_) => dl.check_rate()?,
                    Ok(Some(Ok(c))) => dl.chunk(sink, &c)?,
                    Ok(Some(Err(e))) => return Err(self.classify("GET", key, e)),
                    Ok(None) => return Ok(Some(dl.bytes)),
                }
            }
        };
        let deadline = self.settings.deadline;
        rt.block_on(async {
            match tokio::time::timeout(deadline, stream).await {
                Ok(r) => r,
                Err(_) => Err(RemoteError::Unreachable(format!(
                    "{what}: not finished within {deadline:?} (PIPELINE_REMOTE_DEADLINE); given up"
                ))),
            }
        })
    }

    fn contains(&self, key: &RemoteKey) -> Result<bool, RemoteError> {
        let rt = runtime().map_err(RemoteError::Other)?;
        let path = StorePath::from(key.path());
        match rt.block_on(self.store.head(&path)) {
            Ok(_) => Ok(true),
            Err(object_store::Error::NotFound { .. }) => Ok(false),
            Err(e) => Err(self.classify("HEAD", key, e)),
        }
    }

    fn put(&self, key: &RemoteKey, bytes: &[u8]) -> Result<(), RemoteError> {
        let rt = runtime().map_err(RemoteError::Other)?;
        let path = StorePath::from(key.path());
        let payload = object_store::PutPayload::from(bytes.to_vec());
        match rt.block_on(self.store.put(&path, payload)) {
            Ok(_) => Ok(()),
            Err(e) => Err(self.classify("PUT", key, e)),
        }
    }

    fn parallelism(&self) -> usize {
        self.settings.parallelism
    }
}

/// Keys and region of one profile of the AWS shared files: `AWS_SHARED_CREDENTIALS_FILE`
/// (default `~/.aws/credentials`, sections `[NAME]`) and `AWS_CONFIG_FILE` (default
/// `~/.aws/config`, sections `[default]` and `[profile NAME]`), profile `AWS_PROFILE` or
/// `default`. Missing files or keys are simply absent.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct AwsProfile {
    pub key_id: Option<String>,
    pub secret: Option<String>,
    pub token: Option<String>,
    pub region: Option<String>,
}

impl AwsProfile {
    pub fn from_files() -> AwsProfile {
        let home = std::env::var_os("HOME").map(std::path::PathBuf::from);
        let file = |var: &str, default: &str| {
            std::env::var_os(var)
                .map(std::path::PathBuf::from)
                .or_else(|| home.as_ref().map(|h| h.join(".aws").join(default)))
                .and_then(|p| std::fs::read_to_string(p).ok())
                .unwrap_or_default()
        };
        let profile = std::env::var("AWS_PROFILE").unwrap_or_else(|_| "default".into());
        AwsProfile::parse(
            &file("AWS_SHARED_CREDENTIALS_FILE", "credentials"),
            &file("AWS_CONFIG_FILE", "config"),
            &profile,
        )
    }

    /// The profile's values from the two files' texts.
    pub fn parse(credentials: &str, config: &str, profile: &str) -> AwsProfile {
        let creds = ini_section(credentials, profile);
        let config_section = if profile == "default" {
            "default".to_string()
        } else {
            format!("profile {profile}")
        };
        let conf = ini_section(config, &config_section);
        AwsProfile {
            key_id: creds.get("aws_access_key_id").cloned(),
            secret: creds.get("aws_secret_access_key").cloned(),
            token: creds.get("aws_session_token").cloned(),
            region: conf.get("region").cloned(),
        }
    }
}

/// `key = value` pairs of section `[name]` of an INI text (comments `#`/`;`).
fn ini_section(text: &str, name: &str) -> std::collections::BTreeMap<String, String> {
    let mut out = std::collections::BTreeMap::new();
    let mut inside = false;
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(section) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            inside = section.trim() == name;
            continue;
        }
        if inside && let Some((k, v)) = line.split_once('=') {
            out.insert(k.trim().to_ascii_lowercase(), v.trim().to_string());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::Digest;

    #[test]
    fn file_remote_round_trip_and_absence() {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("file://{}/cache", dir.path().display());
        let c = ObjectCache::new(&url, Settings::default()).unwrap();
        let k = RemoteKey::Object(Digest::of(b"bytes"));
        assert_eq!(c.get(&k).unwrap(), None);
        assert!(!c.contains(&k).unwrap());
        c.put(&k, b"bytes").unwrap();
        assert!(c.contains(&k).unwrap());
        assert_eq!(c.get(&k).unwrap().as_deref(), Some(&b"bytes"[..]));
        // The layout on disk is the Bazel one.
        let on_disk = dir.path().join("cache").join(k.path());
        assert_eq!(std::fs::read(on_disk).unwrap(), b"bytes");
    }

    #[test]
    fn aws_shared_files_give_the_profile_keys_and_region() {
        let creds = "[default]\naws_access_key_id = AKIA1\naws_secret_access_key = s1\n\n\
                     # the lab's\n[lab]\naws_access_key_id=AKIA2\naws_secret_access_key=s2\n\
                     aws_session_token = t2\n";
        let config = "[default]\nregion = eu-west-1\n[profile lab]\nregion=us-east-2\n";
        assert_eq!(
            AwsProfile::parse(creds, config, "default"),
            AwsProfile {
                key_id: Some("AKIA1".into()),
                secret: Some("s1".into()),
                token: None,
                region: Some("eu-west-1".into())
            }
        );
        let lab = AwsProfile::parse(creds, config, "lab");
        assert_eq!(lab.token.as_deref(), Some("t2"));
        assert_eq!(lab.region.as_deref(), Some("us-east-2"));
        assert_eq!(AwsProfile::parse("", "", "x"), AwsProfile::default());
    }

    #[test]
    fn credentials_in_object_store_urls_are_refused() {
        let e = ObjectCache::new("s3://key:secret@bucket/p", Settings::default())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("environment"), "{e}");
        assert!(!e.contains("secret"), "{e}");
    }
}
