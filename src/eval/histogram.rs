//! The deviation histogram: shares of values per bin.

use super::metrics::HistogramBin;

/// Shares of `values` in the bins given by ascending `edges` (the last bin is open above).
pub fn histogram(values: &[f64], edges: &[f64]) -> Vec<HistogramBin> {
    let n = values.len().max(1) as f64;
    (0..edges.len())
        .map(|b| {
            let lo = edges[b];
            let hi = edges.get(b + 1).copied();
            let count = values
                .iter()
                .filter(|&&v| v >= lo && hi.is_none_or(|h| v < h))
                .count();
            HistogramBin {
                lo_m: lo,
                hi_m: hi,
                share: count as f64 / n,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_shares_sum_to_one_and_the_last_bin_is_open() {
        let h = histogram(
            &[0.0, 4.9, 5.0, 12.0, 25.0, 99.0],
            &[0.0, 5.0, 10.0, 15.0, 20.0],
        );
        assert_eq!(h.len(), 5);
        assert_eq!(h[4].hi_m, None);
        assert!((h[0].share - 2.0 / 6.0).abs() < 1e-12);
        assert!((h[4].share - 2.0 / 6.0).abs() < 1e-12);
        assert!((h.iter().map(|b| b.share).sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
