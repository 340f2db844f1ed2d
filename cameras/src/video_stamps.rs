//! Frame stamps of a video, from the container where it has them.

/// Turns the container position reported after each `read()` into seconds
/// since the first frame.
///
/// The container's time is trusted as long as it strictly increases; some
/// containers report 0 or garbage for every frame. From the first bad value on,
/// stamps advance by `1 / nominal fps` per frame index (or by 1 without a
/// usable fps), continuing from the last good stamp so they never jump back.
#[derive(Debug, Clone)]
pub(crate) struct StampClock {
    /// Seconds per frame index when the container time is not usable.
    fallback_step_secs: f64,
    /// False from the first unusable container position on.
    container_trusted: bool,
    last: Option<LastStamp>,
}

#[derive(Debug, Clone, Copy)]
struct LastStamp {
    index: u64,
    msec: f64,
    stamp_secs: f64,
}

impl StampClock {
    pub(crate) fn new(nominal_fps: Option<f64>) -> StampClock {
        StampClock {
            fallback_step_secs: nominal_fps.map_or(1.0, |fps| 1.0 / fps),
            container_trusted: true,
            last: None,
        }
    }

    /// Stamp of the decoded frame `index`; `container_msec` is
    /// `CAP_PROP_POS_MSEC` right after reading it. Indices must increase.
    pub(crate) fn stamp_secs(&mut self, index: u64, container_msec: f64) -> f64 {
        let usable = container_msec.is_finite() && container_msec >= 0.0;
        let stamp_secs = match self.last {
            None => {
                // Lost frames before the first decoded one: only the index
                // can say how long they lasted.
                self.container_trusted = usable;
                index as f64 * self.fallback_step_secs
            }
            Some(last) => {
                if self.container_trusted && usable && container_msec > last.msec {
                    last.stamp_secs + (container_msec - last.msec) / 1000.0
                } else {
                    self.container_trusted = false;
                    let frames_since = index.saturating_sub(last.index).max(1);
                    last.stamp_secs + frames_since as f64 * self.fallback_step_secs
                }
            }
        };
        self.last = Some(LastStamp {
            index,
            msec: container_msec,
            stamp_secs,
        });
        stamp_secs
    }
}

#[cfg(test)]
mod tests {
    use super::StampClock;

    fn stamps(nominal_fps: Option<f64>, container_msec: &[f64]) -> Vec<f64> {
        let mut clock = StampClock::new(nominal_fps);
        container_msec
            .iter()
            .enumerate()
            .map(|(index, &msec)| clock.stamp_secs(index as u64, msec))
            .collect()
    }

    fn assert_close(actual: &[f64], expected: &[f64]) {
        assert_eq!(actual.len(), expected.len());
        for (a, e) in actual.iter().zip(expected) {
            assert!((a - e).abs() < 1e-9, "{actual:?} != {expected:?}");
        }
    }

    #[test]
    fn container_time_is_made_relative_to_first_frame() {
        let got = stamps(Some(25.0), &[1000.0, 1040.0, 1100.0]);
        assert_close(&got, &[0.0, 0.04, 0.1]);
    }

    #[test]
    fn all_zero_container_time_falls_back_to_fps() {
        let got = stamps(Some(10.0), &[0.0, 0.0, 0.0, 0.0]);
        assert_close(&got, &[0.0, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn negative_container_time_without_fps_falls_back_to_index() {
        let got = stamps(None, &[-1.0, -1.0, -1.0]);
        assert_close(&got, &[0.0, 1.0, 2.0]);
    }

    #[test]
    fn time_going_back_switches_to_fps_without_jumping_back() {
        let got = stamps(Some(10.0), &[0.0, 100.0, 200.0, 150.0, 400.0]);
        // The container is no longer trusted after 150 < 200, even when it
        // increases again.
        assert_close(&got, &[0.0, 0.1, 0.2, 0.3, 0.4]);
    }

    #[test]
    fn lost_frames_keep_their_share_of_time() {
        let mut clock = StampClock::new(Some(10.0));
        assert_close(&[clock.stamp_secs(0, 0.0)], &[0.0]);
        assert_close(&[clock.stamp_secs(1, 0.0)], &[0.1]);
        // Index 2 and 3 unreadable.
        assert_close(&[clock.stamp_secs(4, 0.0)], &[0.4]);
    }
}
