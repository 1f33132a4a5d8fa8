//! Foot contacts: detected on the source by height and speed, measured on the result.
//!
//! A foot joint is *in contact* at a sample when it is within `height_fraction` hip heights
//! of its lowest point over the clip and moves slower than `speed_fraction` hip heights per
//! second (central differences), for at least `min_samples` samples in a row. During
//! contacts the foot should stay put: the *sliding* of a joint is its horizontal (x, z)
//! displacement between two consecutive samples that are both in contact, in millimetres
//! (model units are metres). *Below ground* is how far the joint goes under y = 0.

use glam::DVec3;

/// Thresholds of contact detection, relative to the source's hip height (so they hold in
/// any unit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSettings {
    /// Highest a joint may be above its lowest point over the clip, in hip heights
    /// (default 0.05: about 4.5 cm on an adult).
    pub height_fraction: f64,
    /// Fastest a joint may move, in hip heights per second (default 0.25: about 0.22 m/s).
    pub speed_fraction: f64,
    /// Shortest contact, samples (default 3); shorter runs are not contacts.
    pub min_samples: usize,
}

impl Default for ContactSettings {
    fn default() -> Self {
        ContactSettings {
            height_fraction: 0.05,
            speed_fraction: 0.25,
            min_samples: 3,
        }
    }
}

/// Contact flags of one joint's model-space path, sampled at `times_secs`.
#[must_use]
pub fn detect(
    times_secs: &[f64],
    positions: &[DVec3],
    hip_height: f64,
    settings: &ContactSettings,
) -> Vec<bool> {
    let n = positions.len().min(times_secs.len());
    if n == 0 {
        return Vec::new();
    }
    let lowest = positions[..n]
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min);
    let max_height = lowest + settings.height_fraction * hip_height;
    let max_speed = settings.speed_fraction * hip_height;
    let mut flags: Vec<bool> = (0..n)
        .map(|f| {
            let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
            let dt = times_secs[b] - times_secs[a];
            let speed = if dt > 0.0 {
                (positions[b] - positions[a]).length() / dt
            } else {
                0.0
            };
            positions[f].y <= max_height && speed <= max_speed
        })
        .collect();
    // Drop runs shorter than the minimum.
    let mut f = 0;
    while f < n {
        if !flags[f] {
            f += 1;
            continue;
        }
        let start = f;
        while f < n && flags[f] {
            f += 1;
        }
        if f - start < settings.min_samples {
            flags[start..f].iter_mut().for_each(|x| *x = false);
        }
    }
    flags
}

/// Sliding during contacts: (mean, max) horizontal displacement per sample, in thousandths
/// of the model unit (mm for metres), over consecutive sample pairs both in contact;
/// `(0, 0)` without such pairs.
#[must_use]
pub fn sliding_per_sample(positions: &[DVec3], contacts: &[bool]) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max = 0.0f64;
    let mut pairs = 0usize;
    for f in 1..positions.len().min(contacts.len()) {
        if contacts[f] && contacts[f - 1] {
            let d = positions[f] - positions[f - 1];
            let mm = 1000.0 * (d.x * d.x + d.z * d.z).sqrt();
            sum += mm;
            max = max.max(mm);
            pairs += 1;
        }
    }
    if pairs == 0 {
        (0.0, 0.0)
    } else {
        (sum / pairs as f64, max)
    }
}

/// Where a joint should stay during each contact: per sample, the joint's position at the
/// first sample of its contact run (raised to the floor y = 0 if below it); `None` outside
/// contacts.
#[must_use]
pub fn held_positions(positions: &[DVec3], contacts: &[bool]) -> Vec<Option<DVec3>> {
    let mut anchor = None;
    positions
        .iter()
        .zip(contacts)
        .map(|(p, &c)| {
            if !c {
                anchor = None;
                return None;
            }
            Some(*anchor.get_or_insert(DVec3::new(p.x, p.y.max(0.0), p.z)))
        })
        .collect()
}

/// Contacts and their quality for one foot joint.
#[derive(Clone, Debug, PartialEq)]
pub struct FootReport {
    /// The source joint whose contacts were detected.
    pub source_joint: String,
    /// The target joint it drives.
    pub target_joint: String,
    /// Contact flag per sample (the result's key times).
    pub contacts: Vec<bool>,
    /// Mean sliding of the target joint during contacts, mm per sample.
    pub sliding_mean_mm: f64,
    /// Largest sliding of the target joint during contacts, mm per sample.
    pub sliding_max_mm: f64,
    /// The source joint's own mean sliding during contacts, scaled onto the target
    /// (× the hip-height ratio), mm per sample: what a perfect transfer reproduces.
    pub source_sliding_mean_mm: f64,
    /// Lowest height of the target joint over the clip, model units (negative: below
    /// the floor y = 0).
    pub lowest_height: f64,
    /// Per sample, where the target joint should stay to hold the contact
    /// ([`held_positions`]); what foot-contact holding pulls the foot to.
    pub held_positions: Vec<Option<DVec3>>,
    /// The target leg `[upper, lower, foot]` (the foot's mapped parent chain), for a
    /// two-bone IK hold; `None` where the foot has no mapped parents (it is placed by
    /// position, as RobotExpressive's).
    pub leg: Option<[marionette_core::JointIndex; 3]>,
}

impl FootReport {
    /// Samples in contact.
    #[must_use]
    pub fn contact_samples(&self) -> usize {
        self.contacts.iter().filter(|&&c| c).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_two_contacts_with_a_swing_between() {
        // 1 m/s walk: planted for 10 samples, swing 10 samples at 1 m/s and 10 cm up,
        // planted again. 100 Hz, hip height 1 m.
        let times: Vec<f64> = (0..30).map(|f| f as f64 / 100.0).collect();
        let positions: Vec<DVec3> = (0..30)
            .map(|f| match f {
                0..=9 => DVec3::ZERO,
                10..=19 => DVec3::new((f - 9) as f64 * 0.01, 0.1, 0.0),
                _ => DVec3::new(0.1, 0.0, 0.0),
            })
            .collect();
        let c = detect(&times, &positions, 1.0, &ContactSettings::default());
        assert!(c[..9].iter().all(|&x| x), "{c:?}");
        assert!(c[10..20].iter().all(|&x| !x), "{c:?}");
        assert!(c[21..].iter().all(|&x| x), "{c:?}");
        assert_eq!(sliding_per_sample(&positions, &c), (0.0, 0.0));
        // Slide 1 mm per sample horizontally while in contact.
        let sliding: Vec<DVec3> = (0..10)
            .map(|f| DVec3::new(f as f64 * 1e-3, 0.0, 0.0))
            .collect();
        let (mean, max) = sliding_per_sample(&sliding, &[true; 10]);
        assert!((mean - 1.0).abs() < 1e-9 && (max - 1.0).abs() < 1e-9);
        // Held where each contact starts.
        let held = held_positions(&positions, &c);
        assert_eq!(held[5], Some(DVec3::ZERO));
        assert_eq!(held[15], None);
        assert_eq!(held[25], Some(DVec3::new(0.1, 0.0, 0.0)));
    }
}
