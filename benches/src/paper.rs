//! The paper's measurements (Zuffo & Lopes, section 5, Tables 1 and 2): seconds on an SGI Indigo
//! R4000 for a 128x128x60 MRI head, image sizes chosen so that `X*Y/SR` runs from 0 to 1.5 million
//! in steps of 100,000.

/// One row of Table 1 or 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// Image width and height, pixels (0 x 0: the constant time alone).
    pub x: u32,
    pub y: u32,
    /// `X * Y / SR / 1000` as the paper prints it (its nominal value, not recomputed).
    pub units_k: u32,
    /// `T_Levoy`, seconds.
    pub levoy_s: f64,
    /// `T_New` (the proposed pipeline), seconds.
    pub new_s: f64,
}

/// One of the two tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperTable {
    /// 1 or 2.
    pub number: u8,
    /// The figure that plots it (14 or 15).
    pub figure: u8,
    /// The sampling rate SR: distance between samples along a ray, in voxels.
    pub sr: f32,
    pub rows: [PaperRow; 16],
}

const fn row(x: u32, y: u32, units_k: u32, levoy_s: f64, new_s: f64) -> PaperRow {
    PaperRow { x, y, units_k, levoy_s, new_s }
}

/// Table 1: SR = 0.2.
pub const TABLE_1: PaperTable = PaperTable {
    number: 1,
    figure: 14,
    sr: 0.2,
    rows: [
        row(0, 0, 0, 22.0, 1.0),
        row(141, 142, 100, 34.0, 10.0),
        row(200, 200, 200, 41.0, 18.0),
        row(245, 245, 300, 51.0, 27.0),
        row(283, 283, 400, 60.0, 36.0),
        row(316, 317, 500, 70.0, 45.0),
        row(346, 347, 600, 79.0, 54.0),
        row(374, 374, 700, 89.0, 62.0),
        row(400, 400, 800, 100.0, 71.0),
        row(424, 424, 900, 108.0, 80.0),
        row(447, 447, 1000, 118.0, 89.0),
        row(469, 469, 1100, 129.0, 98.0),
        row(490, 490, 1200, 137.0, 106.0),
        row(510, 510, 1300, 148.0, 115.0),
        row(529, 529, 1400, 156.0, 125.0),
        row(547, 548, 1500, 166.0, 133.0),
    ],
};

/// Table 2: SR = 0.8.
pub const TABLE_2: PaperTable = PaperTable {
    number: 2,
    figure: 15,
    sr: 0.8,
    rows: [
        row(0, 0, 0, 23.0, 1.0),
        row(282, 283, 100, 44.0, 18.0),
        row(400, 400, 200, 64.0, 35.0),
        row(489, 490, 300, 85.0, 50.0),
        row(560, 560, 400, 107.0, 66.0),
        row(632, 633, 500, 126.0, 84.0),
        row(692, 693, 600, 147.0, 98.0),
        row(748, 749, 700, 170.0, 115.0),
        row(800, 800, 800, 190.0, 131.0),
        row(848, 849, 900, 211.0, 147.0),
        row(894, 895, 1000, 231.0, 163.0),
        row(938, 939, 1100, 251.0, 180.0),
        row(979, 980, 1200, 274.0, 197.0),
        row(1019, 1020, 1300, 292.0, 211.0),
        row(1058, 1059, 1400, 312.0, 228.0),
        row(1095, 1096, 1500, 334.0, 246.0),
    ],
};

pub const TABLES: [PaperTable; 2] = [TABLE_1, TABLE_2];

/// The paper's own numbers through the paper's model, fitted the way this crate fits ours:
/// `T1` is the size-0 row of `T_Levoy`; `T2` and `T3` are least-squares slopes through the origin
/// per `X*Y/SR` unit (the paper has no sample counts), of `T_Levoy - T1` and of `T_New`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperFit {
    pub t1_s: f64,
    /// Seconds per `X*Y/SR` unit.
    pub t2_per_unit: f64,
    pub t3_per_unit: f64,
}

impl PaperTable {
    /// See [`PaperFit`].
    #[must_use]
    pub fn fit(&self) -> PaperFit {
        let t1_s = self.rows[0].levoy_s;
        let units = |r: &PaperRow| f64::from(r.units_k) * 1e3;
        let slope = |y: &dyn Fn(&PaperRow) -> f64| {
            let (sxy, sxx) =
                self.rows.iter().fold((0.0, 0.0), |(sxy, sxx), r| (sxy + units(r) * y(r), sxx + units(r) * units(r)));
            sxy / sxx
        };
        PaperFit { t1_s, t2_per_unit: slope(&|r| r.levoy_s - t1_s), t3_per_unit: slope(&|r| r.new_s) }
    }

    /// `X*Y/SR` of row `i` computed from its X and Y (the paper rounds it to the nominal value).
    #[must_use]
    pub fn units(&self, i: usize) -> f64 {
        let r = &self.rows[i];
        f64::from(r.x) * f64::from(r.y) / f64::from(self.sr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_sizes_give_the_nominal_units_within_half_a_percent_but_one() {
        for table in TABLES {
            for (i, r) in table.rows.iter().enumerate().skip(1) {
                let nominal = f64::from(r.units_k) * 1e3;
                let off = (table.units(i) / nominal - 1.0).abs();
                // As printed: Table 2's 560 x 560 gives 392,000, not 400,000 (566 x 566 would).
                let allowed = if (table.number, i) == (2, 4) { 0.021 } else { 0.005 };
                assert!(off < allowed, "table {} row {i}: {off}", table.number);
            }
        }
    }

    #[test]
    fn the_paper_is_in_case_3() {
        for table in TABLES {
            let fit = table.fit();
            assert!(fit.t2_per_unit > fit.t3_per_unit, "table {}: {fit:?}", table.number);
        }
    }
}
