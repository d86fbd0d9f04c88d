//! Large arrays of plain data on 2 MiB pages.
//!
//! An incoherent ray's walk through a big mesh reads a few BVH nodes and
//! triangle packets scattered over tens of megabytes. With 4 KiB pages
//! nearly every one of those reads also misses the TLB and walks the page
//! tables first; with 2 MiB pages a 1M-triangle mesh spans a few dozen TLB
//! entries. On Linux an array of at least one huge page is therefore moved
//! into an anonymous mapping advised `MADV_HUGEPAGE` (the kernel's
//! transparent huge pages, where it allows them); elsewhere, for small
//! arrays, or if mapping fails, it stays in its `Vec`. Either way it reads
//! the same: a slice.

use std::fmt;
use std::mem::size_of;
use std::ops::{Deref, DerefMut};

use bytemuck::Pod;

/// The size of a huge page (x86-64 and aarch64 Linux).
const HUGE_PAGE: usize = 2 << 20;

/// An array of `T` that lives on huge pages when it is big enough.
pub struct LargeArray<T: Pod> {
    storage: Storage<T>,
}

enum Storage<T> {
    Heap(Vec<T>),
    /// `len` elements from byte `offset` of `map` (the first 2 MiB
    /// boundary in it, so that whole huge pages cover the array).
    Mapped {
        map: memmap2::MmapMut,
        offset: usize,
        len: usize,
    },
}

impl<T: Pod> LargeArray<T> {
    /// Whether the elements are in a huge-page mapping.
    pub fn is_mapped(&self) -> bool {
        matches!(self.storage, Storage::Mapped { .. })
    }

    /// A mapping holding a copy of `items`, if the platform has one.
    fn mapped(items: &[T]) -> Option<Storage<T>> {
        let bytes = std::mem::size_of_val(items);
        if !cfg!(target_os = "linux") || bytes < HUGE_PAGE || size_of::<T>() == 0 {
            return None;
        }
        let mut map = memmap2::MmapOptions::new()
            .len(bytes + HUGE_PAGE)
            .map_anon()
            .ok()?;
        #[cfg(target_os = "linux")]
        map.advise(memmap2::Advice::HugePage).ok()?;
        let offset = map.as_ptr().align_offset(HUGE_PAGE);
        map[offset..offset + bytes].copy_from_slice(bytemuck::cast_slice(items));
        Some(Storage::Mapped {
            map,
            offset,
            len: items.len(),
        })
    }
}

impl<T: Pod> From<Vec<T>> for LargeArray<T> {
    fn from(items: Vec<T>) -> Self {
        let storage = Self::mapped(&items).unwrap_or(Storage::Heap(items));
        Self { storage }
    }
}

impl<T: Pod> Deref for LargeArray<T> {
    type Target = [T];

    #[inline]
    fn deref(&self) -> &[T] {
        match &self.storage {
            Storage::Heap(items) => items,
            Storage::Mapped { map, offset, len } => {
                bytemuck::cast_slice(&map[*offset..*offset + len * size_of::<T>()])
            }
        }
    }
}

impl<T: Pod> DerefMut for LargeArray<T> {
    #[inline]
    fn deref_mut(&mut self) -> &mut [T] {
        match &mut self.storage {
            Storage::Heap(items) => items,
            Storage::Mapped { map, offset, len } => {
                bytemuck::cast_slice_mut(&mut map[*offset..*offset + *len * size_of::<T>()])
            }
        }
    }
}

impl<T: Pod> Default for LargeArray<T> {
    fn default() -> Self {
        Self {
            storage: Storage::Heap(Vec::new()),
        }
    }
}

impl<T: Pod> Clone for LargeArray<T> {
    fn clone(&self) -> Self {
        Self::from(self.to_vec())
    }
}

impl<T: Pod> fmt::Debug for LargeArray<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LargeArray")
            .field("len", &self.len())
            .field("mapped", &self.is_mapped())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_arrays_stay_on_the_heap() {
        let a = LargeArray::from(vec![1u32, 2, 3]);
        assert!(!a.is_mapped());
        assert_eq!(&a[..], &[1, 2, 3]);
    }

    #[test]
    fn large_arrays_read_and_write_the_same_mapped_or_not() {
        let items: Vec<u64> = (0..(HUGE_PAGE as u64 / 8) * 3 + 5).collect();
        let mut a = LargeArray::from(items.clone());
        assert_eq!(a.is_mapped(), cfg!(target_os = "linux"));
        assert_eq!(&a[..], &items[..]);
        assert_eq!(a.as_ptr().align_offset(HUGE_PAGE), 0, "whole huge pages");
        a[7] = 42;
        let b = a.clone();
        assert_eq!(b[7], 42);
        assert_eq!(b.len(), items.len());
        assert_eq!(LargeArray::<u64>::default().len(), 0);
    }
}
