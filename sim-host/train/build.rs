//! Links this package's tests with an rpath to libtorch when the `torch` feature is on, so that they run
//! without LD_LIBRARY_PATH.

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if std::env::var_os("CARGO_FEATURE_TORCH").is_some()
        && let Some(lib) = std::env::var_os("LIBTORCH")
    {
        let lib = std::path::Path::new(&lib).join("lib");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    }
}
