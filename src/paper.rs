//! The figures the paper publishes (Tang, Hou, Claramunt and Hu 2020, Tables 3 to 5), which the
//! comparison report and the comparison plot show beside ours.

/// The paper's Table 3 (averages over 5 trials): collisions, delta_dF, max deviation, length.
pub const PAPER_TABLE3: [(&str, [f64; 4]); 4] = [
    ("Paper UQP, average", [2.2, 5.03, 31.41, 1028.58]),
    ("Paper proposed, average", [0.8, 0.97, 10.73, 834.01]),
    ("Paper UQP, maximum", [4.0, 5.36, 42.31, 1050.10]),
    ("Paper proposed, maximum", [2.0, 1.20, 22.47, 876.04]),
];

/// The paper's Table 4 (the best trial of each method): collisions, delta_dF, max deviation, length.
pub const PAPER_TABLE4: [(&str, [f64; 4]); 2] = [
    ("Paper UQP", [1.0, 5.25, 24.64, 1050.10]),
    ("Paper proposed", [0.0, 0.60, 4.27, 807.29]),
];

/// The reductions against UQP that the paper quotes for Table 4 (section 6.1), in percent:
/// delta_dF and trajectory length.
pub const PAPER_TABLE4_REDUCTION_PCT: [f64; 2] = [-88.59, -22.79];

/// The paper's Table 5: share of deviations per 5 m bin, UQP ("previous") and proposed ("improved").
pub const PAPER_TABLE5: [(&str, [f64; 5]); 2] = [
    ("Paper UQP", [64.91, 16.32, 10.29, 4.44, 4.04]),
    ("Paper proposed", [100.0, 0.0, 0.0, 0.0, 0.0]),
];
