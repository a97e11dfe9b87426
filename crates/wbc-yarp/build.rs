//! Finds YARP through `WBC_YARP_PREFIX` (set by `eval "$(scripts/yarp --print-env)"`) and
//! compiles the C++ shim against it. Without the variable the crate still builds, with
//! the cfg `wbc_yarp` off: the binary then says how to build with YARP, and the tests
//! skip, so the rest of the workspace never needs YARP.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=WBC_YARP_PREFIX");
    println!("cargo:rerun-if-changed=shim/wbc_yarp_shim.cpp");
    println!("cargo:rerun-if-changed=shim/wbc_yarp_robot.cpp");
    println!("cargo:rustc-check-cfg=cfg(wbc_yarp)");
    let Some(prefix) = std::env::var_os("WBC_YARP_PREFIX").filter(|p| !p.is_empty()) else {
        return;
    };
    let prefix = PathBuf::from(prefix);
    let include = prefix.join("include");
    let lib = prefix.join("lib");
    // A variable that names no YARP install is a mistake to stop at, not to build around:
    // the binary would otherwise silently lack the bridge.
    if !include.join("yarp/dev/PolyDriver.h").is_file() {
        panic!(
            "WBC_YARP_PREFIX={} holds no YARP install (no include/yarp/dev/PolyDriver.h): \
             run `eval \"$(scripts/yarp --print-env)\"`, or unset WBC_YARP_PREFIX to build without YARP",
            prefix.display()
        );
    }
    cc::Build::new()
        .cpp(true)
        .std("c++17")
        .file("shim/wbc_yarp_shim.cpp")
        // `wbc-yarp robot`: the plant served to YARP as an iCub.
        .file("shim/wbc_yarp_robot.cpp")
        // -isystem: YARP's headers are not ours to warn about.
        .flag(format!("-isystem{}", include.display()))
        .warnings(true)
        .compile("wbc_yarp_shim");
    println!("cargo:rustc-link-search=native={}", lib.display());
    for l in ["YARP_dev", "YARP_sig", "YARP_os", "YARP_init"] {
        println!("cargo:rustc-link-lib=dylib={l}");
    }
    // The binaries and tests find YARP's libraries without LD_LIBRARY_PATH.
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    println!("cargo:rustc-cfg=wbc_yarp");
    // Where the tests find yarpserver, yarpdev and yarp, and YARP's plugin data.
    println!("cargo:rustc-env=WBC_YARP_BUILT_PREFIX={}", prefix.display());
}
