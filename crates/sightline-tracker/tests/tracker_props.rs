//! Device input never panics the tracker or poisons its estimate (proptest): random
//! streams of gyro samples, compass words, accelerometer and magnetometer samples —
//! with NaNs, infinities, huge values, E002/E004, missing fields and times that stall or
//! go back — through every filter. The estimate stays a finite unit quaternion and
//! prediction at any horizon stays finite.

use glam::DVec3;
use proptest::prelude::*;

use sightline_sensors::Sample;
use sightline_sensors::{AccelSample, CompassReading, GyroSample, MagSample};
use sightline_tracker::{DeclinationSource, FilterKind, Mode, Tracker, TrackerConfig};

/// A value a broken device might send.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -10.0f64..10.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
        1 => Just(0.0),
    ]
}

fn vec3() -> impl Strategy<Value = DVec3> {
    (wild(), wild(), wild()).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

#[derive(Clone, Debug)]
enum Input {
    Gyro(DVec3),
    Word(Option<f64>, Option<f64>, Option<f64>, u16),
    Accel(DVec3),
    Mag(DVec3),
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        8 => vec3().prop_map(Input::Gyro),
        2 => (
            proptest::option::of(wild()),
            proptest::option::of(wild()),
            proptest::option::of(wild()),
            prop_oneof![Just(0u16), Just(2), Just(4)],
        )
            .prop_map(|(h, p, r, e)| Input::Word(h, p, r, e)),
        2 => vec3().prop_map(|v| Input::Accel(v * 3.0)),
        2 => vec3().prop_map(|v| Input::Mag(v * 10.0)),
    ]
}

fn sample(t: f64, i: &Input) -> Sample {
    match i {
        Input::Gyro(w) => Sample::Gyro(GyroSample { t_s: t, rate_rps: *w, device_t_s: None }),
        Input::Word(h, p, r, e) => Sample::Tcm2(CompassReading {
            t_s: t,
            heading_rad: *h,
            pitch_rad: *p,
            roll_rad: *r,
            field_ut: None,
            temperature_c: None,
            error_code: *e,
            usable: *e == 0,
        }),
        Input::Accel(a) => Sample::Accel(AccelSample { t_s: t, specific_force_mps2: *a }),
        Input::Mag(m) => Sample::Mag(MagSample { t_s: t, field_ut: *m }),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn any_stream_leaves_a_finite_unit_estimate(
        steps in proptest::collection::vec((input(), prop_oneof![8 => Just(0.001), 1 => Just(0.0), 1 => Just(-0.05), 1 => Just(0.3)]), 1..400),
    ) {
        for filter in FilterKind::ALL {
            let mut tracker = Tracker::new(TrackerConfig {
                filter,
                declination: DeclinationSource::Fixed(0.2),
                ..TrackerConfig::default()
            });
            let mut t = 0.0;
            for (i, dt) in &steps {
                t += dt;
                tracker.push(t, &sample(t, i));
                for mode in Mode::ALL {
                    let e = tracker.estimate_in(mode);
                    let q = e.ned_from_sensor;
                    prop_assert!(q.is_finite(), "{filter:?} {mode:?}: {e:?}");
                    prop_assert!((q.length() - 1.0).abs() < 1e-6, "{filter:?} {mode:?}: |q| = {}", q.length());
                    prop_assert!(e.rate_rps.is_finite());
                    for h in [0.0, 0.016, 1.0] {
                        prop_assert!(e.predict(e.t_s + h).is_finite());
                    }
                }
            }
        }
    }
}
