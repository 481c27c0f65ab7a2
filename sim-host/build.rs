//! With the `train` feature, link the binaries with an rpath to libtorch so that they run
//! without LD_LIBRARY_PATH.

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if std::env::var_os("CARGO_FEATURE_TRAIN").is_some()
        && let Some(lib) = std::env::var_os("LIBTORCH")
    {
        let lib = std::path::Path::new(&lib).join("lib");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    }
}
