//! Name-keyed seeds: a block's (or a drawn parameter's) random stream depends on the run seed
//! and a name only, not on the order of anything in the file. The lowest layer of the core with
//! `diag`: the pipeline loader and the engine both use it.

/// Mixes the run seed with a block's instance name (FNV-1a then SplitMix64), so each block's random
/// stream depends on the seed and its name only, not on the order of blocks in the file.
pub fn mix_seed(seed: u64, name: &str) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    let mut z = seed ^ h;
    z = z.wrapping_add(0x9e3779b97f4a7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}
