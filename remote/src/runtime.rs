//! The one async runtime behind the blocking [`engine::remote::RemoteCache`] calls, and the
//! TLS crypto provider (ring) that the HTTP clients use.
//!
//! Requests are made from the engine's worker threads with `block_on`; the runtime's own two
//! threads drive the sockets and timers.

use std::sync::OnceLock;

/// The shared runtime, built on first use (it fails only if the OS refuses threads or an
/// epoll descriptor).
pub(crate) fn runtime() -> Result<&'static tokio::runtime::Runtime, String> {
    static RT: OnceLock<Result<tokio::runtime::Runtime, String>> = OnceLock::new();
    RT.get_or_init(|| {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("pipeline-remote")
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start the runtime for remote requests: {e}"))
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// Installs ring as the process's TLS crypto provider (once; a provider installed by someone
/// else first is kept).
pub(crate) fn install_crypto() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // ring rather than rustls' default aws-lc-rs: aws-lc is a large C build that would add
        // minutes to every clean build. rustls deprecates ring's provider only because it has
        // no post-quantum key exchange, which a cache of public results does not need.
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
    });
}
