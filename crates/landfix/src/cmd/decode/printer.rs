//! The message printer of `landfix decode`: one JSON object per message (its fields, a
//! readable `name`, and for the chosen DBC message its `signal` or `signal_error`), counted by
//! type for the summary.

use std::collections::BTreeMap;
use std::io::Write;

use landfix_proto::Message;
use landfix_proto::can::dbc::SignalDecoder;

/// Prints each decoded message as a JSON line (unless `summary`) and counts them by type.
pub(super) struct Printer<W: Write> {
    pub(super) out: W,
    pub(super) counts: BTreeMap<String, u64>,
    pub(super) err: Option<anyhow::Error>,
    pub(super) summary: bool,
    pub(super) signal: Option<SignalDecoder>,
    pub(super) signal_errors: BTreeMap<String, u64>,
}

impl<W: Write> Printer<W> {
    /// Prints one message as a JSON line (type, units-named fields, plus a readable `name`).
    pub(super) fn handle(&mut self, m: Message) {
        let name = m.type_name();
        // DBC signal of a CAN frame of the chosen message (checked: checksum, counter).
        let mut signal = None;
        if let (Message::Can(f), Some(d)) = (&m, self.signal.as_mut())
            && f.id == d.message_id()
        {
            let r = d.decode_checked(f);
            if let Err(e) = &r {
                *self.signal_errors.entry(e.to_string()).or_insert(0) += 1;
            }
            signal = Some((r, d.spec.name.clone(), d.unit().to_string()));
        }
        if !self.summary && self.err.is_none() {
            let r = serde_json::to_value(m)
                .map_err(anyhow::Error::from)
                .and_then(|mut v| {
                    if let Some(o) = v.as_object_mut() {
                        o.insert("name".into(), name.clone().into());
                        match signal {
                            Some((Ok(x), n, u)) => {
                                let j = serde_json::json!({"name": n, "value": x, "unit": u});
                                o.insert("signal".into(), j);
                            }
                            Some((Err(e), _, _)) => {
                                o.insert("signal_error".into(), e.to_string().into());
                            }
                            None => {}
                        }
                    }
                    serde_json::to_writer(&mut self.out, &v)?;
                    self.out.write_all(b"\n")?;
                    Ok(())
                });
            if let Err(e) = r {
                self.err = Some(e);
            }
        }
        *self.counts.entry(name).or_insert(0) += 1;
    }
}
