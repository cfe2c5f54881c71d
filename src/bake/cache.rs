//! The F cache: each material's BSSRDF grid kept between runs, since baking F is the slowest
//! step of a bake and depends on the material alone. One file per parameter set
//! (`bssrdf-<crc32 of the parameters>.safetensors`, checked against the parameters on load, so a
//! hash collision or a foreign file is baked anew, never misread).
//!
//! It lives where caches belong (`$XDG_CACHE_HOME/weavelight`, else `~/.cache/weavelight`) or in
//! a directory the user names, and it is bounded: after each file written, the least recently
//! used F files (by modification time, which a hit refreshes) are removed until the cache fits
//! its cap. Only F files are ever removed. Files are written atomically (`crate::io`), so runs
//! that share a cache, on one machine or on a cluster's file system, never read a partial F.

use crate::optics::grid::BssrdfParams;
use crate::optics::{self, BssrdfGrid};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// The default cap of a cache's F files, bytes: about twenty F of the default grid.
pub const DEFAULT_MAX_BYTES: u64 = 1 << 30;

/// A directory of F files with a size cap.
#[derive(Clone, Debug)]
pub struct BssrdfCache {
    dir: PathBuf,
    max_bytes: u64,
}

impl BssrdfCache {
    /// A cache in `dir` (created when first written) that keeps at most `max_bytes` of F files.
    pub fn new(dir: impl Into<PathBuf>, max_bytes: u64) -> Self {
        Self {
            dir: dir.into(),
            max_bytes,
        }
    }

    /// `$XDG_CACHE_HOME/weavelight`, or `$HOME/.cache/weavelight` where `XDG_CACHE_HOME` is
    /// unset or not absolute (as the XDG base directory specification says); `None` with
    /// neither.
    pub fn default_dir() -> Option<PathBuf> {
        let absolute = |var: &str| {
            std::env::var_os(var)
                .map(PathBuf::from)
                .filter(|p| p.is_absolute())
        };
        absolute("XDG_CACHE_HOME")
            .or_else(|| absolute("HOME").map(|home| home.join(".cache")))
            .map(|base| base.join("weavelight"))
    }

    /// The cache's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file that holds F for `params`.
    fn path_for(&self, params: &BssrdfParams) -> PathBuf {
        self.dir.join(file_name(params))
    }

    /// F for exactly `params`, if the cache holds it; a hit counts as a use for eviction.
    pub fn load(&self, params: &BssrdfParams) -> Option<BssrdfGrid> {
        let path = self.path_for(params);
        let f = optics::store::load_expecting(&path, params).ok()?;
        // Best effort: a read-only cache still serves, it only evicts less well.
        if let Ok(file) = std::fs::File::open(&path) {
            let _ = file.set_modified(SystemTime::now());
        }
        Some(f)
    }

    /// Keeps `f` (made from `params`) and evicts the least recently used F files beyond the
    /// cap. Best effort: a cache that cannot be written only costs the next run the bake.
    pub fn store(&self, params: &BssrdfParams, f: &BssrdfGrid) {
        let path = self.path_for(params);
        if std::fs::create_dir_all(&self.dir).is_ok() && optics::store::save(&path, f).is_ok() {
            self.evict(&path);
        }
    }

    /// Removes F files, least recently used first, until the cache holds at most its cap;
    /// `keep` (the file just written) stays even when it alone is over the cap.
    fn evict(&self, keep: &Path) {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return;
        };
        let mut files: Vec<(SystemTime, u64, PathBuf)> = entries
            .flatten()
            .filter(|e| is_f_file(&e.file_name().to_string_lossy()))
            .filter_map(|e| {
                let meta = e.metadata().ok().filter(|m| m.is_file())?;
                Some((meta.modified().ok()?, meta.len(), e.path()))
            })
            .collect();
        let mut total: u64 = files.iter().map(|(_, len, _)| len).sum();
        files.sort();
        for (_, len, path) in files {
            if total <= self.max_bytes {
                break;
            }
            if path != keep && std::fs::remove_file(&path).is_ok() {
                total -= len;
            }
        }
    }
}

/// The name of the cache's file of F for `params`: `bssrdf-<crc32 of their JSON>.safetensors`
/// (also what a catalogue plan reports for each F).
pub fn file_name(params: &BssrdfParams) -> String {
    let key = serde_json::to_string(params).expect("params serialise");
    format!("bssrdf-{:08x}.safetensors", crc32fast::hash(key.as_bytes()))
}

/// Whether `name` is an F file of a cache (what [`BssrdfCache::evict`] may remove).
fn is_f_file(name: &str) -> bool {
    name.strip_prefix("bssrdf-")
        .and_then(|rest| rest.strip_suffix(".safetensors"))
        .is_some_and(|hash| hash.len() == 8 && hash.bytes().all(|b| b.is_ascii_hexdigit()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn params(seed: u64) -> BssrdfParams {
        BssrdfParams::smallest(seed)
    }

    /// Sets the modification time of `params`' file `age_s` seconds into the past.
    fn age(cache: &BssrdfCache, params: &BssrdfParams, age_s: u64) {
        let file = std::fs::File::open(cache.path_for(params)).unwrap();
        file.set_modified(SystemTime::now() - Duration::from_secs(age_s))
            .unwrap();
    }

    #[test]
    fn the_least_recently_used_f_goes_first_and_nothing_else_is_removed() {
        let dir = tempfile::tempdir().unwrap();
        let notes = dir.path().join("notes.txt");
        std::fs::write(&notes, vec![b'x'; 100_000]).unwrap();
        let (a, b, c) = (params(1), params(2), params(3));
        let f = |p: &BssrdfParams| BssrdfGrid::bake(p, || {}).unwrap().0;
        let size = {
            let probe = BssrdfCache::new(dir.path().join("probe"), u64::MAX);
            probe.store(&a, &f(&a));
            std::fs::metadata(probe.path_for(&a)).unwrap().len()
        };
        // Room for two F files.
        let cache = BssrdfCache::new(dir.path(), 2 * size + size / 2);
        cache.store(&a, &f(&a));
        age(&cache, &a, 300);
        cache.store(&b, &f(&b));
        age(&cache, &b, 200);
        // A hit on `a` makes `b` the least recently used.
        assert_eq!(cache.load(&a), Some(f(&a)));
        cache.store(&c, &f(&c));
        assert!(cache.load(&a).is_some() && cache.load(&c).is_some());
        assert!(cache.load(&b).is_none(), "b was evicted");
        assert!(notes.exists(), "only F files are evicted");
    }

    #[test]
    fn a_file_for_other_parameters_is_not_served() {
        let dir = tempfile::tempdir().unwrap();
        let cache = BssrdfCache::new(dir.path(), u64::MAX);
        let (a, b) = (params(1), params(2));
        cache.store(&a, &BssrdfGrid::bake(&a, || {}).unwrap().0);
        // `b`'s file name holding `a`'s F (a hash collision, or a file copied by hand).
        std::fs::rename(cache.path_for(&a), cache.path_for(&b)).unwrap();
        assert!(cache.load(&b).is_none());
    }

    #[test]
    fn the_default_directory_follows_xdg() {
        // Read-only: the environment is the process's, shared by every test thread.
        if let Some(dir) = BssrdfCache::default_dir() {
            assert!(dir.is_absolute() && dir.ends_with("weavelight"), "{dir:?}");
        }
        assert!(is_f_file("bssrdf-0a1b2c3d.safetensors"));
        assert!(!is_f_file("bssrdf-notes.safetensors") && !is_f_file("paper.bake"));
    }
}
