//! Our EGM96 grid (NGA's 15′ heights, bilinear) against an independent implementation:
//! the `egm96` crate's spherical-harmonic synthesis of the model from its coefficients
//! (degree and order 360), at points spread over the globe.

use sightline_core::geoid::undulation_m;
use sightline_core::rng::Rng;

#[test]
fn the_grid_agrees_with_the_models_synthesis() {
    let mut rng = Rng::new(96);
    let mut worst = (0.0f64, 0.0, 0.0);
    let mut sum2 = 0.0;
    let n = 400;
    for _ in 0..n {
        // Uniform over the sphere's area.
        let lat = (2.0 * rng.uniform() - 1.0).asin().to_degrees();
        let lon = 360.0 * rng.uniform() - 180.0;
        let ours = undulation_m(lat, lon).expect("in range");
        let theirs = egm96::egm96_compute_altitude_offset(lat, lon);
        let d = ours - theirs;
        sum2 += d * d;
        if d.abs() > worst.0.abs() {
            worst = (d, lat, lon);
        }
    }
    let rms = (sum2 / f64::from(n)).sqrt();
    eprintln!(
        "geoid: grid − synthesis over {n} points: rms {rms:.3} m, worst {:.3} m at {:.3}, {:.3}",
        worst.0, worst.1, worst.2
    );
    // The grid's own error (15′ bilinear, rounded to 1 cm) is centimetres over most of
    // the globe and a few decimetres over the steepest geoid (trenches, the Himalaya);
    // a wrong row, column or sign would be tens of metres.
    assert!(rms < 0.1, "rms {rms}");
    assert!(worst.0.abs() < 0.75, "{worst:?}");
    // EGM96's extremes (on the grid's nodes): +85.39 m at 8.25° S 147.25° E (New
    // Guinea), −106.99 m at 4.75° N 78.75° E (south of India).
    assert!((undulation_m(-8.25, 147.25).expect("in range") - 85.39).abs() < 0.01);
    assert!((undulation_m(4.75, 78.75).expect("in range") + 106.99).abs() < 0.01);
}
