//! The `safety:` section (issue 22): its validation into `safety::SafetySpec`.

use super::Checker;
use super::raw::RawSafety;
use crate::safety::SafetySpec;

impl Checker {
    pub(super) fn safety(&mut self, raw: &RawSafety) -> SafetySpec {
        let radius = raw.keep_out_radius_m.as_ref().map(|r| self.bounded_scalar("safety.keep_out_radius_m", r, true));
        let angle = raw.corridor_half_angle_deg.as_ref().map(|a| {
            let field = "safety.corridor_half_angle_deg";
            let n = self.errors.len();
            let s = self.scalar(field, a);
            let (lo, hi) = (s.lowest(), s.highest());
            let positive = lo > 0.0 || matches!(s, crate::sampling::Scalar::LogNormal { .. });
            if self.errors.len() == n && !(positive && hi <= 90.0) {
                self.fail_value(
                    field,
                    a,
                    format!("must be in (0, 90] degrees in every draw; the draws can span [{lo}, {hi}]"),
                );
            }
            s
        });
        SafetySpec { keep_out_radius_m: radius, corridor_half_angle_deg: angle }
    }
}
