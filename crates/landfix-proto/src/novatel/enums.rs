//! NovAtel enumerations. Kept as raw integers (unknown values must not fail a log) with name
//! tables for ASCII decoding/encoding and JSON output.

use serde::{Serialize, Serializer};

macro_rules! novatel_enum {
    ($(#[$m:meta])* $name:ident($repr:ty) { $($(#[$vm:meta])* $variant:ident = $val:expr),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $name(pub $repr);
        #[allow(missing_docs)]
        impl $name {
            $($(#[$vm])* pub const $variant: $name = $name($val);)*
            /// The ASCII name, if known.
            pub fn name(self) -> Option<&'static str> {
                match self.0 {
                    $($val => Some(stringify!($variant)),)*
                    _ => None,
                }
            }
            /// Parses an ASCII name (or a decimal number for unknown values).
            pub fn from_name(s: &[u8]) -> Option<Self> {
                $(if s == stringify!($variant).as_bytes() { return Some($name($val)); })*
                crate::text::u32_field(s).and_then(|v| <$repr>::try_from(v).ok()).map($name)
            }
        }
        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self.name() {
                    Some(n) => s.serialize_str(n),
                    None => s.serialize_u64(u64::from(self.0)),
                }
            }
        }
    };
}

novatel_enum!(
    /// Quality of the receiver's GPS time (header byte).
    TimeStatus(u8) {
        UNKNOWN = 20, APPROXIMATE = 60, COARSEADJUSTING = 80, COARSE = 100,
        COARSESTEERING = 120, FREEWHEELING = 130, FINEADJUSTING = 140, FINE = 160,
        FINESTEERING = 180, SATTIME = 200,
    }
);

novatel_enum!(
    /// Solution status; only `SOL_COMPUTED` (0) is usable.
    SolutionStatus(u32) {
        SOL_COMPUTED = 0, INSUFFICIENT_OBS = 1, NO_CONVERGENCE = 2, SINGULARITY = 3,
        COV_TRACE = 4, TEST_DIST = 5, COLD_START = 6, V_H_LIMIT = 7, VARIANCE = 8,
        RESIDUALS = 9, DELTA_POS = 10, NEGATIVE_VAR = 11, INTEGRITY_WARNING = 13,
        INS_INACTIVE = 14, INS_ALIGNING = 15, INS_BAD = 16, IMU_UNPLUGGED = 17, PENDING = 18,
        INVALID_FIX = 19, UNAUTHORIZED = 20, INVALID_RATE = 22,
    }
);

novatel_enum!(
    /// Position or velocity type.
    PositionType(u32) {
        NONE = 0, FIXEDPOS = 1, FIXEDHEIGHT = 2, FLOATCONV = 4, WIDELANE = 5, NARROWLANE = 6,
        DOPPLER_VELOCITY = 8, SINGLE = 16, PSRDIFF = 17, WAAS = 18, PROPAGATED = 19,
        OMNISTAR = 20, L1_FLOAT = 32, IONOFREE_FLOAT = 33, NARROW_FLOAT = 34, L1_INT = 48,
        WIDE_INT = 49, NARROW_INT = 50, RTK_DIRECT_INS = 51, INS = 52, INS_PSRSP = 53,
        INS_PSRDIFF = 54, INS_RTKFLOAT = 55, INS_RTKFIXED = 56, OMNISTAR_HP = 64,
        OMNISTAR_XP = 65, CDGPS = 66, PPP_CONVERGING = 68, PPP = 69,
    }
);

novatel_enum!(
    /// SPAN INS status (INSPVA).
    InsStatus(u32) {
        INS_INACTIVE = 0, INS_ALIGNING = 1, INS_HIGH_VARIANCE = 2, INS_SOLUTION_GOOD = 3,
        INS_SOLUTION_FREE = 6, INS_ALIGNMENT_COMPLETE = 7, DETERMINING_ORIENTATION = 8,
        WAITING_INITIALPOS = 9,
    }
);

/// Port address ↔ ASCII name (COM1 = 0x20 seen in real logs; 0xA0 = ICOM1 is inferred).
pub(crate) fn port_name(addr: u8) -> &'static str {
    match addr {
        0x20 => "COM1",
        0x40 => "COM2",
        0x60 => "COM3",
        0xA0 => "ICOM1",
        0xC0 => "ICOM2",
        _ => "COM1",
    }
}

pub(crate) fn port_address(name: &[u8]) -> u8 {
    // Virtual-port suffixes (`COM1_30`) keep the physical port.
    let base = name.split(|&b| b == b'_').next().unwrap_or(name);
    match base {
        b"COM1" => 0x20,
        b"COM2" => 0x40,
        b"COM3" => 0x60,
        b"ICOM1" => 0xA0,
        b"ICOM2" => 0xC0,
        _ => 0,
    }
}
