//! Classical CAN: the frame type, candump `-L` logs, slcan (Lawicel) serial framing, and DBC
//! signal decoding/encoding (parsed with `can-dbc`; the bit extraction is ours).

pub mod candump;
pub mod dbc;
pub mod slcan;

use serde::{Serialize, Serializer, ser::SerializeStruct};

use crate::text::ShortStr;

/// One classical CAN frame (0–8 data bytes), with the log time when the source carries one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CanFrame {
    /// 11-bit or 29-bit identifier (no flag bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote transmission request.
    pub rtr: bool,
    /// Error frame (candump id with the 0x20000000 bit).
    pub error: bool,
    /// Data length, 0–8.
    pub len: u8,
    /// Data (bytes past `len` are zero).
    pub data: [u8; 8],
    /// Log timestamp, ns (candump: wall-clock since the Unix epoch; slcan: 0–59 999 ms
    /// wrapping adapter time × 10⁶). `None` when the source has none.
    pub timestamp_ns: Option<u64>,
    /// Interface name from a candump log (`can0`).
    pub iface: ShortStr<16>,
}

impl CanFrame {
    /// A data frame with a standard (11-bit) or extended id.
    pub fn new(id: u32, extended: bool, data: &[u8]) -> Self {
        let mut d = [0u8; 8];
        let n = data.len().min(8);
        d[..n].copy_from_slice(&data[..n]);
        Self {
            id,
            extended,
            len: n as u8,
            data: d,
            ..Self::default()
        }
    }
    /// The used data bytes.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

impl Serialize for CanFrame {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut hex = String::with_capacity(16);
        for b in self.payload() {
            hex.push_str(&format!("{b:02X}"));
        }
        let mut st = s.serialize_struct("CanFrame", 8)?;
        st.serialize_field("id", &self.id)?;
        st.serialize_field("id_hex", &format!("{:X}", self.id))?;
        st.serialize_field("extended", &self.extended)?;
        st.serialize_field("rtr", &self.rtr)?;
        st.serialize_field("error", &self.error)?;
        st.serialize_field("len", &self.len)?;
        st.serialize_field("data_hex", &hex)?;
        st.serialize_field("timestamp_ns", &self.timestamp_ns)?;
        if !self.iface.as_bytes().is_empty() {
            st.serialize_field("iface", &self.iface)?;
        } else {
            st.skip_field("iface")?;
        }
        st.end()
    }
}
