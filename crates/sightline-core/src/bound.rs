//! The registration-error bound as a value: how far from its label, 95 % of the time, a
//! landmark's true line of sight lies, from the orientation's and the position's standard
//! errors and the largest source of them. The tracker computes it
//! (`sightline_tracker::bound`); the drive loop carries it with a display frame; the
//! overlay draws it as a ring about each anchor.

/// The 95 % radius of a circular two-dimensional normal error, in σ: √(−2 ln 0.05).
pub const K95: f64 = 2.447_746_830_680_816;

/// The largest source of a bound.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// No orientation yet.
    #[default]
    NoOrientation,
    /// The compass map (uncalibrated, or what calibration left).
    CompassMap,
    /// The compass's latency, at the head's rate.
    Latency,
    /// The gyros' bias and scale since the last compass word trusted (a disturbed or
    /// silent compass).
    CompassLost,
    /// The head's motion.
    Motion,
    /// The prediction's horizon.
    Prediction,
    /// The GPS position.
    Position,
}

impl Source {
    /// What the HUD says.
    #[must_use]
    pub fn says(self) -> &'static str {
        match self {
            Self::NoOrientation => "no orientation yet",
            Self::CompassMap => "recalibrate: compass map",
            Self::Latency => "recalibrate: compass latency",
            Self::CompassLost => "compass disturbed or silent",
            Self::Motion => "compass disagrees with the gyros",
            Self::Prediction => "turning fast",
            Self::Position => "GPS poor or lost",
        }
    }
}

/// Terms in quadrature, and the largest.
#[derive(Clone, Copy, Debug, Default)]
pub struct Terms {
    sum_sq: f64,
    largest: (f64, Source),
}

impl Terms {
    /// Add a standard error `sigma` from `source`.
    #[must_use]
    pub fn with(mut self, source: Source, sigma: f64) -> Self {
        let s = if sigma.is_finite() { sigma.abs() } else { f64::INFINITY };
        self.sum_sq += s * s;
        if s > self.largest.0 {
            self.largest = (s, source);
        }
        self
    }

    /// The sum, and the largest source.
    #[must_use]
    pub fn total(self) -> (f64, Source) {
        (self.sum_sq.sqrt(), self.largest.1)
    }
}

/// One estimate's bound at a display time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// The orientation's standard error at that time, per axis, radians (the prediction
    /// included).
    pub orientation_rad: f64,
    /// The position's, horizontal and vertical, m.
    pub position_m: Option<(f64, f64)>,
    /// The largest source of the orientation's.
    pub dominant: Source,
}

impl Bound {
    /// The 95 % bound on the orientation alone (a landmark at infinity), degrees.
    #[must_use]
    pub fn orientation_deg(&self) -> f64 {
        (K95 * self.orientation_rad).to_degrees()
    }

    /// The 95 % bound for a landmark `range_m` away whose own position is uncertain by
    /// `landmark_sigma_m` (1σ, m), degrees; and whether the position is its largest part.
    #[must_use]
    pub fn at(&self, range_m: f64, landmark_sigma_m: Option<f64>) -> (f64, Source) {
        let r = range_m.max(1.0);
        let (h, v) = self.position_m.unwrap_or((0.0, 0.0));
        // Per image axis: the horizontal error across the line of sight, and the vertical.
        let position = (0.5 * (h * h + v * v)).sqrt() / r;
        let own = landmark_sigma_m.filter(|s| s.is_finite()).unwrap_or(0.0) / r;
        let (sigma, source) = Terms::default()
            .with(self.dominant, self.orientation_rad)
            .with(Source::Position, position)
            .with(Source::Position, own)
            .total();
        ((K95 * sigma).to_degrees(), source)
    }
}
