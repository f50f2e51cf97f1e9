//! Only does something with the `python` feature: makes the embedded CPython the one pyo3 was
//! configured with (`PYO3_PYTHON`), so the default build needs no Python at all.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "python")]
    python::configure();
}

#[cfg(feature = "python")]
mod python {
    use std::process::Command;

    pub fn configure() {
        println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
        // Without a RUNPATH the loader may pick another libpython3.11 (Debian's, prefix /usr),
        // whose sys.prefix hides the venv's packages.
        pyo3_build_config::add_libpython_rpath_link_args();
        // The venv is only detected when its bin/ is first on PATH; bake the
        // site-packages of the build interpreter in so the bridge can add it at start-up.
        let config = pyo3_build_config::get();
        let python = std::env::var("PYO3_PYTHON").ok().or_else(|| config.executable().map(String::from));
        if let Some((site, base)) = python.as_deref().and_then(paths) {
            println!("cargo:rustc-env=HIRE_PY_SITE={site}");
            println!("cargo:rustc-env=HIRE_PY_BASE_PREFIX={base}");
        }
    }

    /// The build interpreter's site-packages and base prefix (its standard library's home).
    fn paths(python: &str) -> Option<(String, String)> {
        let script = "import sys, sysconfig; print(sysconfig.get_paths()['purelib']); print(sys.base_prefix)";
        let out = Command::new(python).args(["-c", script]).output().ok()?;
        let text = String::from_utf8(out.stdout).ok()?;
        let mut lines = text.lines().map(str::trim);
        let (site, base) = (lines.next()?.to_owned(), lines.next()?.to_owned());
        (out.status.success() && !site.is_empty()).then_some((site, base))
    }
}
