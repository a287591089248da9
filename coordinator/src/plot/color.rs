//! Colours: a categorical palette for robots and series, and a viridis-like sequential map.

/// Chosen so the first entries contrast with the viridis heat map (warm and light hues first)
/// and no entry is white, which is reserved for marker outlines.
const PALETTE: [[u8; 3]; 24] = [
    [228, 26, 28],   // red
    [255, 127, 0],   // orange
    [31, 119, 180],  // blue
    [247, 129, 191], // pink
    [152, 78, 163],  // purple
    [166, 86, 40],   // brown
    [23, 190, 207],  // cyan
    [0, 0, 0],       // black
    [255, 187, 120], // peach
    [127, 127, 127], // grey
    [44, 160, 44],   // green
    [174, 199, 232], // light blue
    [231, 41, 138],  // magenta
    [188, 189, 34],  // olive
    [255, 152, 150], // salmon
    [197, 176, 213], // lavender
    [102, 194, 165], // teal
    [0, 0, 128],     // navy
    [128, 0, 0],     // maroon
    [255, 215, 0],   // gold
    [0, 128, 128],   // dark teal
    [199, 199, 199], // silver
    [128, 128, 0],   // dark olive
    [140, 86, 75],   // umber
];

/// A categorical palette of 24 distinct colours (robot i gets `palette(i)`); it cycles beyond.
pub fn palette(i: usize) -> [u8; 3] {
    PALETTE[i % PALETTE.len()]
}

/// Viridis sampled at nine evenly spaced points; linear interpolation between them stays
/// close to the perceptually uniform original.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 82, 139],
    [44, 114, 142],
    [33, 145, 140],
    [40, 174, 128],
    [94, 201, 98],
    [173, 220, 48],
    [253, 231, 37],
];

/// A perceptual sequential colormap (viridis-like), `t` clamped to [0, 1]; NaN maps to 0.
pub fn colormap(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let pos = t * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|k| (f64::from(a[k]) + (f64::from(b[k]) - f64::from(a[k])) * f).round() as u8)
}
