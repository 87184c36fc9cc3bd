//! Garage start: snapshot the cascade's slow state, and start a new engine from it
//! ([`crate::stored_state`]).
//!
//! A stored state is held until the first odometer sample. It is applied then if the vehicle
//! stands (raw speed below `odometer.stopped_speed_mps`) and no GNSS fix has initialised the
//! position; otherwise it is refused and the engine starts as usual. Applied, it initialises the
//! position KF (eq. (11)'s state, with the stored covariance), the heading KF (δψ = ψ_raw − ψ
//! stored, eq. (9)'s state) and, in extended mode, the gyro bias (only when the same gyro is in
//! use) and the odometer coefficients (§3.4), so dead reckoning (eq. (10)) runs at once. Each
//! stage restores its own part (`restore` on the speed, heading and position stages).

use nalgebra::Matrix2;

use crate::stored_state::{RestoreStatus, STORED_STATE_VERSION, StoredState, StoredStateError};

use super::heading::HeadingStage;
use super::position::PositionStage;
use super::speed::SpeedStage;

/// The stored state handed to the engine and what became of it.
#[derive(Debug, Clone)]
pub(super) struct Restore {
    pending: Option<StoredState>,
    status: RestoreStatus,
    stopped_speed_mps: f64,
}

pub(super) fn m2(a: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1])
}

fn a2(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

impl Restore {
    pub fn new(stopped_speed_mps: f64) -> Self {
        Self {
            pending: None,
            status: RestoreStatus::NotRequested,
            stopped_speed_mps,
        }
    }

    /// A stored state handed over (validated now); `position_known`: a fix came first.
    pub fn hand_over(
        &mut self,
        state: StoredState,
        position_known: bool,
    ) -> Result<(), StoredStateError> {
        state.validate()?;
        if position_known {
            self.status = RestoreStatus::RefusedGnssFirst;
            return Ok(());
        }
        if state.speed_mps.abs() >= self.stopped_speed_mps {
            self.status = RestoreStatus::RefusedSavedMoving;
            return Ok(());
        }
        self.pending = Some(state);
        self.status = RestoreStatus::Pending;
        Ok(())
    }

    /// What became of the stored state; `fix_since`: a GNSS fix has been accepted.
    pub fn status(&self, fix_since: bool) -> RestoreStatus {
        match self.status {
            RestoreStatus::Applied if fix_since => RestoreStatus::Superseded,
            s => s,
        }
    }

    /// At an odometer sample of raw speed `v_raw_mps`: the pending state to apply now, if the
    /// vehicle stands and no fix initialised the position (else it is refused).
    pub fn due(&mut self, v_raw_mps: f64, position_known: bool) -> Option<StoredState> {
        let state = self.pending.take()?;
        if position_known {
            self.status = RestoreStatus::RefusedGnssFirst;
            return None;
        }
        if v_raw_mps.abs() >= self.stopped_speed_mps {
            self.status = RestoreStatus::RefusedMoving;
            return None;
        }
        self.status = RestoreStatus::Applied;
        Some(state)
    }
}

/// The state to store at engine time `t` (`saved_unix_s` from the caller's wall clock), once
/// position, heading and datum are known. The filter means are stored, not the blended output.
pub(super) fn snapshot(
    saved_unix_s: f64,
    t: f64,
    position: &PositionStage,
    heading: &HeadingStage,
    speed: &SpeedStage,
) -> Option<StoredState> {
    let ((lat_deg, lon_deg, height_m), position_cov) = position.stored()?;
    let (yaw_rad, heading_cov, gyro_bias_radps, gyro) = heading.stored(t)?;
    let (k, pk) = speed.scale_state();
    let state = StoredState {
        version: STORED_STATE_VERSION,
        saved_unix_s,
        lat_deg,
        lon_deg,
        height_m,
        position_cov_m2: a2(&position_cov),
        yaw_rad,
        heading_cov: a2(&heading_cov),
        gyro_bias_radps,
        gyro,
        odometer_scale: [k[0], k[1], k[2]],
        odometer_scale_cov: std::array::from_fn(|i| std::array::from_fn(|j| pk[(i, j)])),
        speed_mps: speed.at(t).v_mps,
    };
    // Never hand out what would not be read back (e.g. a diverged covariance).
    state.validate().ok().map(|()| state)
}
