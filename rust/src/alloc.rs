//! The global allocator of the Python extension ([`Huge`]): every allocation of 2 MiB or more
//! (the sample buffers of a long run: the recorded trajectory, the sampled base and its
//! integrals) gets its own anonymous mapping that starts on a 2 MiB boundary and is advised for
//! transparent huge pages (`madvise(MADV_HUGEPAGE)`, as numpy does for its large arrays), so
//! that the kernel backs it with one page fault per 2 MiB instead of one per 4 KiB. Smaller
//! allocations, and every allocation off Linux, go to the system allocator unchanged.
//!
//! A 100 s run at 5 kHz with its trajectory recorded allocates eleven buffers of 0.5-4 MB,
//! about 9,900 page faults of 4 KiB; on a 2-vCPU virtual machine each costs about 3 us, some
//! 30 ms of a 100 ms run in all (20 faults with this allocator). Contents are never touched:
//! the numbers are the same with or without it. A Rust program can install it with `#[global_allocator] static A: qzsfric::alloc::Huge =
//! qzsfric::alloc::Huge;`.

use std::alloc::{GlobalAlloc, Layout, System};

/// See the module documentation.
pub struct Huge;

/// Size of a transparent huge page on x86-64 and aarch64 with 4 KiB pages [bytes].
const HUGE: usize = 2 << 20;

/// Whether an allocation of layout `l` takes a mapping of its own (its alignment at most
/// 4 KiB, the page alignment a moved mapping keeps).
#[inline]
fn large(l: &Layout) -> bool {
    cfg!(target_os = "linux") && l.size() >= HUGE && l.align() <= 4096
}

// SAFETY: a large layout gets a fresh private mapping of at least its size, aligned to 2 MiB
// (a mapping moved by `realloc` stays page-aligned: 4 KiB, so to the layout's alignment),
// zero-filled, used by nothing else, and unmapped only by `dealloc`
// of the same layout; everything else is the system allocator's, with the layout it was
// given. Whether a layout is large depends on the layout alone, so every block is freed by
// the allocator that made it.
unsafe impl GlobalAlloc for Huge {
    #[inline]
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if large(&l) {
            map(l.size())
        } else {
            System.alloc(l)
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        if large(&l) {
            map(l.size()) // fresh anonymous pages read as zero
        } else {
            System.alloc_zeroed(l)
        }
    }

    #[inline]
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        if large(&l) {
            unmap(p, l.size())
        } else {
            System.dealloc(p, l)
        }
    }

    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller guarantees that new_size, rounded up to l.align(), fits isize.
        let nl = Layout::from_size_align_unchecked(new_size, l.align());
        match (large(&l), large(&nl)) {
            (false, false) => System.realloc(p, l, new_size),
            (true, true) => remap(p, l.size(), new_size),
            _ => {
                let q = self.alloc(nl);
                if !q.is_null() {
                    std::ptr::copy_nonoverlapping(p, q, l.size().min(new_size));
                    self.dealloc(p, l);
                }
                q
            }
        }
    }
}

/// The length of the mapping of a block of `size` bytes: whole huge pages, so that the last,
/// partly used one is a huge page too (at most 2 MiB of memory more per block; touched pages
/// only).
#[cfg(target_os = "linux")]
fn span(size: usize) -> usize {
    size.next_multiple_of(HUGE)
}

/// A private anonymous mapping of [`span`]`(size)` bytes starting on a 2 MiB boundary, advised
/// for huge pages; null if the system refuses.
#[cfg(target_os = "linux")]
unsafe fn map(size: usize) -> *mut u8 {
    let len = span(size);
    let Some(total) = len.checked_add(HUGE) else {
        return std::ptr::null_mut();
    };
    let raw = libc::mmap(
        std::ptr::null_mut(),
        total,
        libc::PROT_READ | libc::PROT_WRITE,
        libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
        -1,
        0,
    );
    if raw == libc::MAP_FAILED {
        return std::ptr::null_mut();
    }
    // Trim the mapping to [start, start + len): mapped, page-aligned ranges of our own.
    let (a, start) = (raw as usize, (raw as usize).next_multiple_of(HUGE));
    if start > a {
        libc::munmap(raw, start - a);
    }
    let tail = a + total - (start + len);
    if tail > 0 {
        libc::munmap((start + len) as *mut libc::c_void, tail);
    }
    // Advice only: if it is refused, the pages are ordinary ones.
    libc::madvise(start as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
    start as *mut u8
}

#[cfg(target_os = "linux")]
unsafe fn unmap(p: *mut u8, size: usize) {
    libc::munmap(p as *mut libc::c_void, span(size));
}

/// Grows or shrinks a mapping of [`map`] in place or by moving its pages (no copy); null if
/// the system refuses (the old block is then left as it was).
#[cfg(target_os = "linux")]
unsafe fn remap(p: *mut u8, old: usize, new: usize) -> *mut u8 {
    let q = libc::mremap(
        p as *mut libc::c_void,
        span(old),
        span(new),
        libc::MREMAP_MAYMOVE,
    );
    if q == libc::MAP_FAILED {
        std::ptr::null_mut()
    } else {
        q as *mut u8
    }
}

// Off Linux no layout is large: these are never called.
#[cfg(not(target_os = "linux"))]
unsafe fn map(_: usize) -> *mut u8 {
    std::ptr::null_mut()
}
#[cfg(not(target_os = "linux"))]
unsafe fn unmap(_: *mut u8, _: usize) {}
#[cfg(not(target_os = "linux"))]
unsafe fn remap(_: *mut u8, _: usize, _: usize) -> *mut u8 {
    std::ptr::null_mut()
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// The VmFlags line of the mapping of /proc/self/smaps that holds `addr`.
    fn flags_at(addr: usize) -> String {
        let smaps = std::fs::read_to_string("/proc/self/smaps").unwrap();
        let mut inside = false;
        for line in smaps.lines() {
            let range = line.split_once(' ').and_then(|(r, _)| r.split_once('-'));
            if let Some((lo, hi)) = range {
                if let (Ok(lo), Ok(hi)) =
                    (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
                {
                    inside = lo <= addr && addr < hi;
                    continue;
                }
            }
            if inside && line.starts_with("VmFlags:") {
                return line.to_string();
            }
        }
        panic!("no mapping holds {addr:#x}");
    }

    #[test]
    fn large_blocks_are_aligned_advised_zeroed_and_keep_their_contents() {
        let a = Huge;
        let l = Layout::array::<f64>(500_001).unwrap(); // 100 s at 5 kHz
        unsafe {
            let p = a.alloc_zeroed(l) as *mut f64;
            assert!(!p.is_null() && p as usize % HUGE == 0);
            let s = std::slice::from_raw_parts_mut(p, 500_001);
            assert!(s.iter().all(|&x| x == 0.0));
            for (i, x) in s.iter_mut().enumerate() {
                *x = i as f64;
            }
            if std::path::Path::new("/sys/kernel/mm/transparent_hugepage/enabled").exists() {
                let f = flags_at(p as usize + (3 << 20));
                assert!(f.contains(" hg"), "{f}");
            }
            // grown (remapped) and shrunk to small (copied): the contents stay
            let q = a.realloc(p as *mut u8, l, 8 * 1_000_000) as *mut f64;
            assert!(!q.is_null());
            assert_eq!(*q.add(500_000), 500_000.0);
            let lq = Layout::array::<f64>(1_000_000).unwrap();
            let r = a.realloc(q as *mut u8, lq, 8 * 1000) as *mut f64;
            assert!(!r.is_null());
            assert!((0..1000).all(|i| *r.add(i) == i as f64));
            a.dealloc(r as *mut u8, Layout::array::<f64>(1000).unwrap());
        }
        // the system allocator keeps what is below 2 MiB or aligned beyond a page
        let at = |size, align| large(&Layout::from_size_align(size, align).unwrap());
        assert!(at(HUGE, 8) && at(HUGE, 4096) && !at(HUGE - 1, 8) && !at(HUGE, 8192));
    }
}
