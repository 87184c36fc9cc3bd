//! Test-only adapters that let `adskalman` act as an oracle for the 2-state linear filters.

use adskalman::{ObservationModel, TransitionModelLinearNoControl};
use nalgebra::{Matrix2, OMatrix, U2};

/// Linear motion x⁺ = F x + w, w ~ N(0, Q).
pub struct Motion {
    pub f: Matrix2<f64>,
    pub ft: Matrix2<f64>,
    pub q: Matrix2<f64>,
}

impl Motion {
    pub fn new(f: Matrix2<f64>, q: Matrix2<f64>) -> Self {
        Self {
            f,
            ft: f.transpose(),
            q,
        }
    }
}

impl TransitionModelLinearNoControl<f64, U2> for Motion {
    fn F(&self) -> &OMatrix<f64, U2, U2> {
        &self.f
    }
    fn FT(&self) -> &OMatrix<f64, U2, U2> {
        &self.ft
    }
    fn Q(&self) -> &OMatrix<f64, U2, U2> {
        &self.q
    }
}

/// Direct observation z = x + v, v ~ N(0, R).
pub struct Identity {
    pub h: Matrix2<f64>,
    pub r: Matrix2<f64>,
}

impl Identity {
    pub fn new(r: Matrix2<f64>) -> Self {
        Self {
            h: Matrix2::identity(),
            r,
        }
    }
}

impl ObservationModel<f64, U2, U2> for Identity {
    fn H(&self) -> &OMatrix<f64, U2, U2> {
        &self.h
    }
    fn HT(&self) -> &OMatrix<f64, U2, U2> {
        &self.h
    }
    fn R(&self) -> &OMatrix<f64, U2, U2> {
        &self.r
    }
}
