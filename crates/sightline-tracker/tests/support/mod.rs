//! The tracker tests' simulated session: the HRL site's `session` scenario, stepped.

#![allow(dead_code)]

/// The simulated rig at the HRL site running the `session` scenario for `seconds`:
/// the rig, ready to step (for a `SimSource`).
pub fn session_rig(seed: u64, seconds: f64) -> sightline_sim::Rig {
    use sightline_sim::{Rig, RigParams, Scenario};
    let site = sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    Rig::new(Scenario::Session, &site, &RigParams::default(), seed, Some(seconds))
}

/// The samples of [`session_rig`], in time order, and the rig's ideal calibration.
pub fn session_samples(
    seed: u64,
    seconds: f64,
) -> (Vec<(f64, sightline_sensors::Sample)>, sightline_core::profile::Profile) {
    use sightline_sensors::source::{Pace, Source};
    use sightline_sim::source::SimSource;
    let rig = session_rig(seed, seconds);
    let profile = rig.ideal_profile();
    let mut source = SimSource::new(rig, Pace::AsFastAsPossible);
    let mut samples = Vec::new();
    while let Some(s) = source.next_blocking() {
        let s = s.expect("decodes");
        samples.push((s.t_s, s.sample));
    }
    (samples, profile)
}
