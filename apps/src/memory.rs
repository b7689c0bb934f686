//! Peak resident memory of this process over a stretch of work (Linux: `VmHWM`, reset by
//! writing 5 to `/proc/self/clear_refs`). The reset starts from the current resident size,
//! which keeps memory freed earlier but retained by the allocator or the driver, so the
//! figure is the process's peak during the work, not the work's own footprint. On a CPU driver (llvmpipe) it includes the
//! "device" buffers; on a GPU those live in device memory, which `prt bench` reports
//! separately as the pipeline's buffer bytes.

/// Starts a new peak: the next [`peak_bytes`] is the high-water mark since now. Returns
/// whether the platform can reset it.
pub fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn status_kib(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The process's peak resident set size since the last [`reset_peak`] (or its start), if
/// the platform reports it.
pub fn peak_bytes() -> Option<u64> {
    status_kib("VmHWM:").map(|kib| kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_sees_a_touched_allocation_and_resets() {
        if !reset_peak() {
            // Not Linux: nothing to measure, and bench reports the column empty.
            assert_eq!(peak_bytes(), None);
            return;
        }
        let before = peak_bytes().expect("VmHWM");
        let block = vec![1u8; 64 << 20];
        std::hint::black_box(&block);
        let during = peak_bytes().expect("VmHWM");
        assert!(during >= before + (60 << 20), "{before} -> {during}");
        drop(block);
        assert!(reset_peak());
        let after = peak_bytes().expect("VmHWM");
        assert!(
            after + (32 << 20) < during,
            "{during} -> {after} after the reset"
        );
    }
}
