#!/usr/bin/env bash
# The whole test suite, as README.md gives it and .ci/run calls it.
# Installs what the tests need on a fresh Debian machine (run as root), then runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."

# The GPU backends run on Mesa's lavapipe when the machine has no GPU: install a Vulkan
# driver only when none is present (in either folder: one `ls` of both failed whenever
# /etc/vulkan/icd.d was missing, and reinstalled on every run).
if ! compgen -G "/usr/share/vulkan/icd.d/*.json" >/dev/null \
    && ! compgen -G "/etc/vulkan/icd.d/*.json" >/dev/null; then
    echo "test-all: no Vulkan driver found; installing mesa-vulkan-drivers libvulkan1"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
    else
        echo "test-all: cannot install (need root and apt-get); GPU tests will fail" >&2
    fi
fi
# The Vulkan backend's tests run under the Khronos validation layer.
if ! ls /usr/share/vulkan/explicit_layer.d/VkLayer_khronos_validation.json >/dev/null 2>&1; then
    echo "test-all: installing vulkan-validationlayers"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq vulkan-validationlayers >/dev/null
    else
        echo "test-all: cannot install the validation layer; the Vulkan tests will fail" >&2
    fi
fi
# `prt view`'s tests open a real window on an X server in memory (Xvfb) and need the X
# libraries winit loads at run time.
if ! command -v Xvfb >/dev/null || ! command -v xauth >/dev/null || ! ls /usr/lib/*/libxkbcommon-x11.so.0 >/dev/null 2>&1; then
    echo "test-all: installing xvfb and the X client libraries"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb xauth libxkbcommon-x11-0 \
            libx11-xcb1 libxcursor1 libxi6 libxrandr2 >/dev/null
    else
        echo "test-all: cannot install Xvfb; the window tests will fail" >&2
    fi
fi
export PRT_VULKAN_VALIDATION=1

# The CPU kernels' AVX-512 builds (16 lanes) run only where the CPU has AVX-512 F, VL, BW
# and DQ; their tests fail elsewhere unless the run allows it, which it does here, loudly.
avx512=yes
for flag in avx512f avx512vl avx512bw avx512dq; do
    grep -qw "$flag" /proc/cpuinfo 2>/dev/null || avx512=no
done
if [ "$avx512" = no ]; then
    echo "test-all: !!! this CPU has no AVX-512: the CPU kernels' AVX-512 builds are NOT tested !!!"
    export PRT_ALLOW_NO_AVX512=1
fi

# Mesa's loader warns on every device open without a runtime dir; give it one.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"

cargo fmt --all --check
# Lints: [workspace.lints] (unsafe_op_in_unsafe_fn, missing_docs) and clippy, as errors.
cargo clippy --workspace --all-targets --features prt/view,prt/vulkan,prt-examples/wgpu -- -D warnings
# Test profile is optimised (Cargo.toml), so numerical tests run at release speed. The
# conformance suite fails when the GPU backends find no adapter, unless
# PRT_ALLOW_NO_ADAPTER=1 is set (then it says so loudly).
cargo test --workspace --all-targets
cargo test --workspace --doc
# Every public item's rustdoc builds without a warning (broken links included).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps
# `prt --backend wgpu|vulkan` and `prt view` exist only with their features: their
# end-to-end tests run here (the window's under Xvfb, on lavapipe).
cargo test -p prt --features view,vulkan --test cli_render --test cli_view
# The embedding example (its own device, window, pass and shader) runs for a few frames.
xvfb-run -a cargo run --example embed --features wgpu -- --frames 10
