//! Garage start: snapshot the cascade's slow state, and start a new engine from it
//! ([`crate::stored_state`]).
//!
//! A stored state is held until the first odometer sample. It is applied then if the vehicle
//! stands (raw speed below `odometer.stopped_speed_mps`) and no GNSS fix has initialised the
//! position; otherwise it is refused and the engine starts as usual. Applied, it initialises the
//! position KF (eq. (11)'s state, with the stored covariance), the heading KF (δψ = ψ_raw − ψ
//! stored, eq. (9)'s state) and, in extended mode, the gyro bias (only when the same gyro is in
//! use) and the odometer coefficients (§3.4), so dead reckoning (eq. (10)) runs at once.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use super::Engine;
// Vertical σ per horizontal σ, as for a fix without its own σ_up.
use super::measurements::SIGMA_UP_PER_HORIZONTAL;
use crate::geodesy::Datum;
use crate::stored_state::{
    RestoreStatus, STORED_STATE_VERSION, StoredGyro, StoredState, StoredStateError,
};

/// The stored state handed to the engine and what became of it.
#[derive(Debug, Clone)]
pub(super) struct Restore {
    pending: Option<StoredState>,
    status: RestoreStatus,
}

impl Default for Restore {
    fn default() -> Self {
        Self {
            pending: None,
            status: RestoreStatus::NotRequested,
        }
    }
}

fn m2(a: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1])
}

fn a2(m: &Matrix2<f64>) -> [[f64; 2]; 2] {
    [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
}

impl Engine {
    /// Hand the engine a stored state (before the first samples). It is validated now and
    /// applied at the first odometer sample if the vehicle stands and no GNSS fix came first;
    /// [`Engine::restore_status`] says which. The age check is the caller's
    /// ([`StoredState::usable_at`]).
    pub fn restore_from(&mut self, state: StoredState) -> Result<(), StoredStateError> {
        state.validate()?;
        if self.position.kf.is_initialised() {
            self.restore.status = RestoreStatus::RefusedGnssFirst;
            return Ok(());
        }
        if state.speed_mps.abs() >= self.cfg.odometer.stopped_speed_mps {
            self.restore.status = RestoreStatus::RefusedSavedMoving;
            return Ok(());
        }
        self.restore.pending = Some(state);
        self.restore.status = RestoreStatus::Pending;
        Ok(())
    }

    /// What became of the stored state.
    pub fn restore_status(&self) -> RestoreStatus {
        match self.restore.status {
            RestoreStatus::Applied if self.sup.last_fix_s.is_some() => RestoreStatus::Superseded,
            s => s,
        }
    }

    /// True while the position comes from a stored state with no GNSS fix accepted since.
    pub fn from_stored_state(&self) -> bool {
        self.restore_status() == RestoreStatus::Applied
    }

    /// The state to store now (`saved_unix_s` from the caller's wall clock), once position,
    /// heading and datum are known. The filter means are stored, not the blended output.
    pub fn stored_state(&self, saved_unix_s: f64) -> Option<StoredState> {
        let datum = self.position.datum.as_ref()?;
        if !self.position.kf.is_initialised() || !self.heading.is_initialised() {
            return None;
        }
        let t = self.sched.t_s();
        let p = self.position.kf.position();
        let (lat_deg, lon_deg, height_m) = datum.enu_to_geodetic([p[0], p[1], self.position.up_m]);
        let yaw_rad = crate::geodesy::wrap_pi(self.heading.yaw_at(self.heading.raw().at(t), t));
        let (k, pk) = self.odo.scale.state();
        let state = StoredState {
            version: STORED_STATE_VERSION,
            saved_unix_s,
            lat_deg,
            lon_deg,
            height_m,
            position_cov_m2: a2(&self.position.kf.position_cov()),
            yaw_rad,
            heading_cov: a2(&self.heading.kf().covariance()),
            gyro_bias_radps: self.heading.kf().bias_radps(),
            gyro: StoredGyro::from(self.heading.raw().source()),
            odometer_scale: [k[0], k[1], k[2]],
            odometer_scale_cov: std::array::from_fn(|i| std::array::from_fn(|j| pk[(i, j)])),
            speed_mps: self.speed.at(t).v_mps,
        };
        // Never hand out what would not be read back (e.g. a diverged covariance).
        state.validate().ok().map(|()| state)
    }

    /// At an odometer sample: apply or refuse a pending stored state.
    pub(super) fn try_restore(&mut self, v_raw_mps: f64) {
        let Some(state) = self.restore.pending.take() else {
            return;
        };
        if self.position.kf.is_initialised() {
            self.restore.status = RestoreStatus::RefusedGnssFirst;
            return;
        }
        if v_raw_mps.abs() >= self.cfg.odometer.stopped_speed_mps {
            self.restore.status = RestoreStatus::RefusedMoving;
            return;
        }
        self.apply(&state);
        self.restore.status = RestoreStatus::Applied;
    }

    fn apply(&mut self, s: &StoredState) {
        let t_now = self.sched.t_s();
        let datum = *self
            .position
            .datum
            .get_or_insert_with(|| Datum::new(s.lat_deg, s.lon_deg, s.height_m));
        let enu = datum.geodetic_to_enu(s.lat_deg, s.lon_deg, s.height_m);
        let p = m2(&s.position_cov_m2);
        self.position
            .kf
            .initialise(t_now, Vector2::new(enu[0], enu[1]), p);
        self.position.up_m = enu[2];
        self.position.sigma_up_m = p[(0, 0)].max(p[(1, 1)]).sqrt() * SIGMA_UP_PER_HORIZONTAL;

        let raw = self.heading.raw().at(t_now);
        let same_gyro = StoredGyro::from(self.heading.raw().source()) == s.gyro;
        let bias = if self.extended && same_gyro {
            s.gyro_bias_radps
        } else {
            0.0
        };
        let mut cov = m2(&s.heading_cov);
        if !(self.extended && same_gyro) {
            // Another gyro (or none yet): keep the yaw, start the bias afresh.
            cov = Matrix2::new(cov[(0, 0)], 0.0, 0.0, self.heading.kf().bias_var());
        }
        self.heading.restore_at(t_now, raw - s.yaw_rad, bias, cov);
        self.position.yaw_prev_rad = self.heading.kf().heading(raw);
        self.sup.heading_rejects = 0;

        if self.extended && self.cfg.odometer.online_scale {
            let k = Vector3::from(s.odometer_scale);
            let pk = Matrix3::from_fn(|i, j| s.odometer_scale_cov[i][j]);
            self.odo.scale.restore(k, pk);
        }
    }
}
