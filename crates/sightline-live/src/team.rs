//! The team's policy in a live session: when to poll the links, when to report where
//! we look, when to publish the crossings of bearing lines, how often to rebuild what the
//! team shares (at most 4 times a second however fast events arrive, twice a second for
//! the fading alone), and what a mark claims. The viewer shows what it gives.

use sightline_cot::{Lookout, Shared, Team};

/// The most a mark may claim of its line of sight, 1σ, degrees (no orientation yet).
pub const MAX_MARK_SIGMA_DEG: f64 = 30.0;

/// A team in a live session.
pub struct TeamSession {
    /// The team: its links, its book and our self-report.
    pub team: Team,
    version: u64,
    built_s: f64,
    lookout: Option<Lookout>,
}

/// What the team shares, rebuilt: the landmarks, and how many were triangulated.
#[derive(Clone, Debug)]
pub struct SharedNow {
    /// Points, members and crossings of bearing lines, as landmarks.
    pub shared: Vec<Shared>,
    /// How many of them are crossings (`triangulated:` ids).
    pub fixes: usize,
}

impl TeamSession {
    /// A session of `team`, nothing shared yet.
    #[must_use]
    pub fn new(team: Team) -> Self {
        Self { team, version: u64::MAX, built_s: f64::NEG_INFINITY, lookout: None }
    }

    /// At `now_s` (Unix seconds), looking along `lookout`: take what the team sent, send
    /// our self SA, publish the crossings due, and, when what is shared changed (or
    /// while any of it fades), what it is now. `ground` gives the ground's height at a
    /// latitude and longitude (a DEM), `fallback_m` the height to put a point without
    /// one at (our own ground).
    pub fn update(
        &mut self,
        now_s: f64,
        lookout: Lookout,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> Option<SharedNow> {
        self.team.poll(now_s);
        self.team.report(now_s, lookout);
        self.lookout = Some(lookout);
        self.team.publish_fixes(now_s, &ground, fallback_m);
        let fading = self.team.book.events().any(|e| e.is_stale(now_s));
        let since = now_s - self.built_s;
        let changed = self.version != self.team.book.version && since >= 0.25;
        if !(changed || (fading && since >= 0.5)) {
            return None;
        }
        let shared = self.team.shared(now_s, &ground, fallback_m);
        let fixes = shared
            .iter()
            .filter(|s| s.landmark.id.starts_with(sightline_cot::book::TRIANGULATED_PREFIX))
            .count();
        (self.version, self.built_s) = (self.team.book.version, now_s);
        Some(SharedNow { shared, fixes })
    }

    /// Mark what the line of sight last reported is on, at `now_s`: `typed_range` the
    /// range the user typed (metres; empty or not a range: none), `sigma_deg` the
    /// tracker's 1σ (none yet: [`MAX_MARK_SIGMA_DEG`]), `refraction_k` the view's. What
    /// was marked, as the panel says it.
    pub fn mark(
        &mut self,
        now_s: f64,
        typed_range: &str,
        sigma_deg: Option<f64>,
        refraction_k: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
    ) -> String {
        let Some(at) = self.lookout else {
            return "no view yet to mark from".to_owned();
        };
        let max_range = sightline_cot::team::MAX_MARK_RANGE_M;
        let typed = typed_range.trim();
        let range = typed.parse::<f64>().ok().filter(|r| sightline_cot::team::is_mark_range(*r));
        // A range typed that is not one is said, not quietly dropped.
        let unused = if typed.is_empty() || range.is_some() {
            String::new()
        } else {
            format!(" (the range {typed:?} was not used: a range is in (0, {max_range}] m)")
        };
        self.team.refraction_k = refraction_k;
        self.team.mark_sigma_deg = sigma_deg
            .filter(|s| s.is_finite() && *s > 0.0)
            .unwrap_or(MAX_MARK_SIGMA_DEG)
            .clamp(0.01, MAX_MARK_SIGMA_DEG);
        let e = self.team.mark(now_s, &at, ground, range);
        match e.bearing {
            Some(b) => {
                format!("marked a bearing line at {:.1}° ({}){unused}", b.bearing_deg, e.uid)
            }
            None => format!("marked a point at {:.5}, {:.5} ({})", e.lat_deg, e.lon_deg, e.uid),
        }
    }
}
