//! Sample positions in the pixel from an Owen-scrambled Sobol
//! (0,2)-sequence, for grids of 2ᵏ×2ᵏ samples a pass.
//!
//! A pass of n×n jittered samples stratifies the pixel within the pass,
//! but passes are independent of each other: K passes place 4K samples no
//! better than K separate 2×2 grids, and an edge through the pixel keeps
//! the error of four samples, only averaged. The first two Sobol
//! dimensions form a (0,2)-sequence in base 2: every aligned run of 4ᵐ
//! points (a pass of 2ᵐ×2ᵐ) is a (0,2m,2)-net, stratified on the n×n grid
//! as before, and so is every aligned run of passes together, so that
//! 2 passes of 2×2 are stratified like 8 points and 4 like a 4×4 grid.
//!
//! Each pixel scrambles the two coordinates with its own nested uniform
//! (Owen) scrambling, by the hash of Burley 2020 ("Practical Hash-based
//! Owen Scrambling", after Laine and Karras 2011). The scrambling keeps
//! the net structure and makes each point uniform over the pixel, so a
//! pixel's mean stays unbiased; its passes are no longer independent (they
//! fill each other's gaps), so the spread of their means overstates the
//! error of the whole, and the frame's estimate comes from probe pixels
//! instead (`estimate::Probes`).

/// Whether pixels of `aa`×`aa` samples a pass take their positions from
/// this sequence (2ᵏ grids; other sizes stay jittered).
pub fn used_for(aa: u32) -> bool {
    aa >= 2 && aa.is_power_of_two()
}

/// The point `index` of the pixel's scrambled sequence, in [0, 1)².
/// `seeds` are the pixel's two scrambling seeds.
pub fn position(index: u32, seeds: (u32, u32)) -> (f32, f32) {
    let x = scramble(index.reverse_bits(), seeds.0);
    let y = scramble(second_dimension(index), seeds.1);
    (unit(x), unit(y))
}

/// The second Sobol dimension (Kollig and Keller 2002): its generator
/// matrix is Pascal's triangle mod 2, applied bit by bit.
fn second_dimension(mut index: u32) -> u32 {
    let (mut result, mut column) = (0u32, 1u32 << 31);
    while index != 0 {
        if index & 1 == 1 {
            result ^= column;
        }
        index >>= 1;
        column ^= column >> 1;
    }
    result
}

/// Nested uniform scrambling of the 32-bit fraction `x`: each bit flips
/// by a hash of the bits above it (Burley 2020's permutation, applied to
/// the reversed bits so that it runs from the most significant down).
fn scramble(x: u32, seed: u32) -> u32 {
    let mut v = x.reverse_bits();
    v = v.wrapping_add(seed);
    v ^= v.wrapping_mul(0x6c50_b47c);
    v ^= v.wrapping_mul(0xb82f_1e52);
    v ^= v.wrapping_mul(0xc7af_e638);
    v ^= v.wrapping_mul(0x8d22_f6e6);
    v.reverse_bits()
}

/// The top 24 bits as a float in [0, 1) (every f32 step, never 1).
fn unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Which cell of an `nx` × `ny` grid of the unit square holds `p`.
    fn cell(p: (f32, f32), nx: u32, ny: u32) -> (u32, u32) {
        ((p.0 * nx as f32) as u32, (p.1 * ny as f32) as u32)
    }

    /// Whether `points` (4ᵐ of them) put exactly one point in every
    /// elementary interval of area 1/4ᵐ: a (0, 2m, 2)-net.
    fn is_net(points: &[(f32, f32)]) -> bool {
        let n = points.len() as u32;
        let bits = n.trailing_zeros();
        (0..=bits).all(|kx| {
            let (nx, ny) = (1 << kx, 1 << (bits - kx));
            let mut seen = vec![false; n as usize];
            points.iter().all(|&p| {
                let (cx, cy) = cell(p, nx, ny);
                let slot = (cy * nx + cx) as usize;
                !std::mem::replace(&mut seen[slot], true)
            })
        })
    }

    #[test]
    fn passes_and_runs_of_passes_are_nets() {
        for seeds in [(0, 0), (1, 2), (0xdead_beef, 0x1234_5678)] {
            let points: Vec<_> = (0..64).map(|i| position(i, seeds)).collect();
            for run in [4usize, 8, 16, 32, 64] {
                for block in points.chunks(run) {
                    assert!(is_net(block), "{run} points from {seeds:?}");
                }
            }
        }
    }

    #[test]
    fn a_pixel_and_its_probe_scramble_independently() {
        // The first point of many pixels and of their probes: their joint
        // cells (4 × 4, of the 2×2 quadrants) are uniform, as independent
        // points' are (χ², 15 degrees of freedom, 0.1%: 37.7). A probe
        // scrambled like its pixel would share its quadrant every time.
        let mut bins = [0u32; 16];
        for s in 0..32_000 {
            let key = crate::sampler::SampleKey::pixel(1, 17.0, s, 3);
            let (ax, ay) = cell(position(0, key.scrambling_seeds()), 2, 2);
            let (bx, by) = cell(position(0, key.probe().scrambling_seeds()), 2, 2);
            bins[((ay * 2 + ax) * 4 + by * 2 + bx) as usize] += 1;
        }
        let expect = 32_000.0 / 16.0;
        let chi2: f64 = bins
            .iter()
            .map(|&b| (f64::from(b) - expect).powi(2) / expect)
            .sum();
        assert!(chi2 < 37.7, "chi2 = {chi2}, bins {bins:?}");
        assert!(used_for(2) && used_for(4) && used_for(16));
        assert!(!used_for(1) && !used_for(3) && !used_for(6));
    }

    #[test]
    fn scrambling_moves_points_but_keeps_them_in_the_unit_square() {
        let a = position(5, (1, 1));
        let b = position(5, (2, 3));
        assert_ne!(a, b);
        for i in 0..1000 {
            let (x, y) = position(i, (i.wrapping_mul(7919), i ^ 0x55));
            assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
        }
    }

    #[test]
    fn scrambled_points_are_uniform_over_pixels() {
        // The first point of many pixels falls uniformly over the pixel:
        // a chi-square over 16 cells (15 degrees of freedom, 0.1%: 37.7).
        // (A bit's flip depends on the seed's bits from the lowest up, so
        // seeds must be hashes, as the pixels' are, not counters.)
        let n = 32_000u32;
        let mut bins = [0u32; 16];
        for s in 0..n {
            let seeds = crate::sampler::SampleKey::pixel(1, 17.0, s, 3).scrambling_seeds();
            let (cx, cy) = cell(position(0, seeds), 4, 4);
            bins[(cy * 4 + cx) as usize] += 1;
        }
        let expect = f64::from(n) / 16.0;
        let chi2: f64 = bins
            .iter()
            .map(|&b| (f64::from(b) - expect).powi(2) / expect)
            .sum();
        assert!(chi2 < 37.7, "chi2 = {chi2}, bins {bins:?}");
    }
}
