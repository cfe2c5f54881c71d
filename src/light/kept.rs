//! Rays kept from one sun position of a bake to the next. Where a yarn's hemisphere rays go and
//! what they meet does not depend on the sun (each cell draws its directions from its own
//! stream); only the light found along them does. L3's gather
//! ([`super::interreflection::GatherPaths`]) and the sky's exposure
//! ([`super::sky_exposure::SkyPaths`]) trace a yarn's rays under the first sun that needs them
//! and keep them, within a budget, for the suns after it.

use std::ops::Deref;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One traced value `T` per slot (a yarn, or a yarn in one bounce), kept once traced while the
/// budget has room.
pub(crate) struct Kept<T> {
    slots: Vec<OnceLock<T>>,
    /// The units (rays, surfaces) the kept values may still take.
    room: AtomicUsize,
}

/// A slot's value: kept in a [`Kept`], or traced for this one use.
pub(crate) enum KeptOrTraced<'a, T> {
    Kept(&'a T),
    Traced(T),
}

impl<T> Deref for KeptOrTraced<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        match self {
            KeptOrTraced::Kept(v) => v,
            KeptOrTraced::Traced(v) => v,
        }
    }
}

impl<T> Kept<T> {
    /// `slots` empty slots, at most `room` units kept in all.
    pub(crate) fn new(slots: usize, room: usize) -> Self {
        Self {
            slots: (0..slots).map(|_| OnceLock::new()).collect(),
            room: AtomicUsize::new(room),
        }
    }

    /// The values kept so far.
    pub(crate) fn values(&self) -> impl Iterator<Item = &T> {
        self.slots.iter().filter_map(OnceLock::get)
    }

    /// Slot `slot`'s value: the kept one where `fits` accepts it, else `trace`'s, kept where
    /// the slot is empty and its `units` fit the room (a slot past the end keeps nothing).
    pub(crate) fn get_or_trace(
        &self,
        slot: usize,
        fits: impl Fn(&T) -> bool,
        units: impl Fn(&T) -> usize,
        trace: impl FnOnce() -> T,
    ) -> KeptOrTraced<'_, T> {
        let Some(cell) = self.slots.get(slot) else {
            return KeptOrTraced::Traced(trace());
        };
        if let Some(v) = cell.get().filter(|v| fits(v)) {
            return KeptOrTraced::Kept(v);
        }
        let value = trace();
        let n = units(&value);
        let room = || {
            self.room
                .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |r| r.checked_sub(n))
                .is_ok()
        };
        if cell.get().is_some() || !room() {
            return KeptOrTraced::Traced(value);
        }
        // The bake asks for one yarn at a time, so the slot is still empty; were it filled
        // meanwhile, the value there is the same trace.
        KeptOrTraced::Kept(cell.get_or_init(|| value))
    }
}
