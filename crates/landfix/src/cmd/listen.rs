//! `landfix listen ADDR`: receive, verify and print landfix pose packets (CRC, sequence gaps).

use anyhow::{Context, Result};
use landfix_io::listen::{ListenLimits, Received, listen};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(clap::Args)]
pub struct ListenArgs {
    /// Address to listen on, e.g. 127.0.0.1:5600.
    pub addr: SocketAddr,
    /// Stop after this many valid packets.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this long without a datagram, s.
    #[arg(long, value_parser = super::flags::seconds_positive)]
    pub idle_s: Option<f64>,
    /// Print each packet as a JSON object instead of a table row.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: ListenArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handler")?;
    }
    let limits = ListenLimits {
        max_packets: a.count,
        idle: a.idle_s.map(|s| Duration::from_secs_f64(s.max(0.0))),
        stop: Some(&stop),
    };
    if !a.json {
        println!(
            "{:>10} {:>8} {:>5} {:>4} {:>6} {:>13} {:>14} {:>15} {:>8} {:>7} {:>8} {:>6}",
            "t_s",
            "seq",
            "gap",
            "st",
            "health",
            "gps_tow_s",
            "lat_deg",
            "lon_deg",
            "hdg_deg",
            "v_mps",
            "sig_e_m",
            "flags"
        );
    }
    let stats = listen(a.addr, limits, |r| {
        match r {
            Received::Packet { packet: p, gap, at } => {
                if a.json {
                    let v = serde_json::json!({
                        "t_rx_s": at.as_secs_f64(), "gap": gap, "sequence": p.sequence,
                        "status": p.status, "health_mask": p.health_mask, "flags": p.flags,
                        "gps_week": p.gps_week, "tow_s": p.tow_s, "t_mono_s": p.t_mono_s,
                        "lat_deg": p.lat_deg, "lon_deg": p.lon_deg, "height_m": p.height_m,
                        "east_m": p.east_m, "north_m": p.north_m, "up_m": p.up_m,
                        "speed_mps": p.speed_mps, "accel_mps2": p.accel_mps2,
                        "heading_deg": p.heading_deg, "yaw_rate_radps": p.yaw_rate_radps,
                        "pitch_rad": p.pitch_rad, "roll_rad": p.roll_rad,
                        "sigma_east_m": p.sigma_east_m, "sigma_north_m": p.sigma_north_m,
                        "sigma_heading_rad": p.sigma_heading_rad, "outage_s": p.outage_s,
                    });
                    println!("{v}");
                } else {
                    println!("{:>10.3} {:>8} {:>5} {:>4} {:>06b} {:>13.3} {:>14.9} {:>15.9} {:>8.3} {:>7.3} {:>8.3} {:>06b}",
                        at.as_secs_f64(), p.sequence, gap, p.status, p.health_mask, p.tow_s,
                        p.lat_deg, p.lon_deg, p.heading_deg, p.speed_mps, p.sigma_east_m, p.flags);
                }
            }
            Received::Invalid(e) => eprintln!("invalid datagram: {e}"),
        }
        true
    })
    .with_context(|| format!("listening on {}", a.addr))?;
    eprintln!(
        "received {} packets, {} missing (sequence gaps), {} out of order, {} invalid ({} CRC errors)",
        stats.seq.received,
        stats.seq.missing,
        stats.seq.out_of_order,
        stats.invalid,
        stats.crc_errors
    );
    Ok(())
}
