//! A lock-free hand-over of large values (grasp sets, paths) from ordinary
//! threads to the real-time loop. The poster boxes the value and swaps it into
//! a `pending` slot; the loop takes it and gives the value it replaces back
//! through a `retired` slot, so that freeing happens on the poster's side,
//! never in the loop. Neither side blocks or takes a lock.

use std::ptr;
use std::sync::atomic::{AtomicPtr, Ordering};

pub struct Mailbox<T> {
    pending: AtomicPtr<T>,
    retired: AtomicPtr<T>,
}

// The slots own their boxes; T crosses threads by value.
unsafe impl<T: Send> Send for Mailbox<T> {}
unsafe impl<T: Send> Sync for Mailbox<T> {}

impl<T> Default for Mailbox<T> {
    fn default() -> Self {
        Self {
            pending: AtomicPtr::new(ptr::null_mut()),
            retired: AtomicPtr::new(ptr::null_mut()),
        }
    }
}

impl<T> Mailbox<T> {
    /// Posts a value for the loop (replacing one not yet taken) and frees what
    /// the loop gave back. Called from ordinary threads.
    pub fn post(&self, value: T) {
        let fresh = Box::into_raw(Box::new(value));
        let old = self.pending.swap(fresh, Ordering::AcqRel);
        if !old.is_null() {
            // SAFETY: a non-null pointer in a slot came from Box::into_raw and
            // is owned by the slot; swapping it out transfers ownership here.
            drop(unsafe { Box::from_raw(old) });
        }
        self.collect();
    }

    /// Frees values the loop has given back.
    pub fn collect(&self) {
        let old = self.retired.swap(ptr::null_mut(), Ordering::AcqRel);
        if !old.is_null() {
            // SAFETY: as in `post`.
            drop(unsafe { Box::from_raw(old) });
        }
    }

    /// Called by the loop: when a value is pending and the retired slot is
    /// free, swaps it with `current` and parks the old value for freeing.
    /// Returns whether `current` changed. Allocation- and lock-free.
    pub fn exchange(&self, current: &mut Option<Box<T>>) -> bool {
        if self.pending.load(Ordering::Acquire).is_null()
            || !self.retired.load(Ordering::Acquire).is_null()
        {
            return false;
        }
        let fresh = self.pending.swap(ptr::null_mut(), Ordering::AcqRel);
        if fresh.is_null() {
            return false;
        }
        // SAFETY: as in `post`.
        let old = current.replace(unsafe { Box::from_raw(fresh) });
        if let Some(old) = old {
            // Only the loop stores into `retired`, and it was empty above.
            self.retired.store(Box::into_raw(old), Ordering::Release);
        }
        true
    }
}

impl<T> Drop for Mailbox<T> {
    fn drop(&mut self) {
        for slot in [&self.pending, &self.retired] {
            let p = slot.swap(ptr::null_mut(), Ordering::AcqRel);
            if !p.is_null() {
                // SAFETY: as in `post`.
                drop(unsafe { Box::from_raw(p) });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn values_arrive_in_order_and_old_ones_come_back() {
        let mb = Mailbox::<Arc<u32>>::default();
        let mut current: Option<Box<Arc<u32>>> = None;
        assert!(!mb.exchange(&mut current));
        let first = Arc::new(1);
        mb.post(first.clone());
        assert!(mb.exchange(&mut current));
        assert_eq!(**current.as_ref().unwrap().as_ref(), 1);
        mb.post(Arc::new(2));
        mb.post(Arc::new(3)); // replaces 2 before the loop saw it
        assert!(mb.exchange(&mut current));
        assert_eq!(**current.as_ref().unwrap().as_ref(), 3);
        // the loop gave `first` back; it is freed by the poster side
        assert_eq!(Arc::strong_count(&first), 2);
        mb.collect();
        assert_eq!(Arc::strong_count(&first), 1);
    }
}
