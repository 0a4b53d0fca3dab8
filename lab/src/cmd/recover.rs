//! `teleop-lab recover IN.mcap OUT.mcap`: rewrites a recording whose station was killed
//! (SIGKILL, power loss: no summary, no footer, a half-written last chunk) as a complete MCAP
//! file — every schema, channel, message and metadata record up to the last complete chunk,
//! then a summary section and the footer — so that readers which seek to the summary (the
//! official Python `mcap` package's `make_reader(f).iter_messages()`, Foxglove) read it. A
//! complete recording is copied the same way.

use crate::cli::RecoverArgs;
use crate::mcap_read::for_each_record;
use anyhow::Context;
use mcap::records::Record as McapRecord;
use std::collections::BTreeSet;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// What [`recover`] copied.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovered {
    /// Messages copied.
    pub messages: u64,
    /// Channels copied.
    pub channels: usize,
    /// Metadata records copied.
    pub metadata: usize,
    /// Why reading the input ended before its footer (a damaged or unfinished file), if it did.
    pub stopped_early: Option<String>,
}

/// Copies what `input` holds up to its first damage into a new, complete `output`: zstd
/// chunks, the summary and the footer. The schema and channel ids are kept.
pub fn recover(input: &Path, output: &Path) -> anyhow::Result<Recovered> {
    let out =
        File::create(output).with_context(|| format!("cannot create {}", output.display()))?;
    let mut writer = mcap::WriteOptions::new()
        .profile("")
        .chunk_size(Some(teleop_record::CHUNK_SIZE))
        .create(BufWriter::new(out))?;
    let mut got = Recovered::default();
    let (mut schemas, mut channels) = (BTreeSet::new(), BTreeSet::new());
    let stopped_early = for_each_record(input, |record| {
        match record {
            McapRecord::Schema { header, data } if schemas.insert(header.id) => {
                writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data)?;
            }
            McapRecord::Channel(c) if channels.insert(c.id) => {
                writer.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )?;
                got.channels += 1;
            }
            McapRecord::Message { header, data } => {
                if !channels.contains(&header.channel_id) {
                    anyhow::bail!(
                        "{}: a message on channel {} before that channel's record",
                        input.display(),
                        header.channel_id
                    );
                }
                writer.write_to_known_channel(&header, &data)?;
                got.messages += 1;
            }
            McapRecord::Metadata(m) => {
                writer.write_metadata(&m)?;
                got.metadata += 1;
            }
            McapRecord::Attachment { header, data, .. } => {
                writer.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data: data.into_owned().into(),
                })?;
            }
            // The summary section repeats schemas and channels; nothing else needs copying.
            _ => {}
        }
        Ok(())
    })?;
    got.stopped_early = stopped_early;
    writer.finish()?;
    Ok(got)
}

/// The whole command: recovers, prints a one-line JSON summary on stdout.
pub fn main(args: &RecoverArgs) -> anyhow::Result<()> {
    let got = recover(&args.input, &args.output)?;
    if let Some(why) = &got.stopped_early {
        eprintln!(
            "recover: {} ends early ({why}): copied everything before it",
            args.input.display()
        );
    }
    println!(
        "{}",
        serde_json::json!({
            "input": args.input.display().to_string(),
            "output": args.output.display().to_string(),
            "messages": got.messages,
            "channels": got.channels,
            "metadata": got.metadata,
            "input_complete": got.stopped_early.is_none(),
            "stopped_early": got.stopped_early,
        })
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;
    use teleop_record::{Entry, Manifest, MasterSample, Motion, Recorder};

    fn sample(k: u64) -> MasterSample {
        MasterSample {
            motion: Motion {
                t_us: k * 1_000,
                x_mm: (k % 1_000) as f64 * 0.5,
                xdot_mm_s: 10.0,
            },
            predicted_n: 0.5,
            rendered_n: 0.5,
            mode: "hc".into(),
            blend_hc: 1.0,
            fade: 1.0,
            energy_mj: 0.0,
            phase: None,
            operator_s: None,
            offset_mm: 0.0,
            rendered_surface_mm: None,
            model_version: None,
        }
    }

    #[test]
    fn a_cut_recording_becomes_a_complete_file_with_every_message_before_the_cut() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.mcap");
        let manifest = Manifest::new("master", "[station]\nrate_hz = 1000.0\n".into());
        let (rec, sink) = Recorder::start(&path, manifest, Instant::now()).unwrap();
        for k in 0..20_000 {
            sink.record(Entry::Sample(sample(k)));
        }
        drop(sink);
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        // Cut in the middle, as a SIGKILL leaves it: no summary, no footer.
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let cut_bytes = std::fs::read(&cut).unwrap();
        assert!(
            mcap::Summary::read(&cut_bytes).is_err()
                || mcap::Summary::read(&cut_bytes).unwrap().is_none()
        );

        let out = dir.path().join("fixed.mcap");
        let got = recover(&cut, &out).unwrap();
        assert!(got.stopped_early.is_some());
        assert!(got.messages > 1_000 && got.messages < 20_000, "{got:?}");
        assert_eq!(got.metadata, 1, "the manifest");

        // The recovered file is complete: a summary that indexes every message, which are
        // the first ones recorded, in order.
        let fixed = std::fs::read(&out).unwrap();
        let summary = mcap::Summary::read(&fixed).unwrap().expect("a summary");
        let stats = summary.stats.expect("statistics");
        assert_eq!(stats.message_count, got.messages);
        let mut k = 0u64;
        for m in mcap::MessageStream::new(&fixed).unwrap() {
            let m = m.unwrap();
            if m.channel.topic == "/master/sample" {
                let s: MasterSample = serde_json::from_slice(&m.data).unwrap();
                assert_eq!(s, sample(k));
                k += 1;
            }
        }
        assert!(k > 1_000);

        // A complete recording is copied whole.
        let again = dir.path().join("again.mcap");
        let all = recover(&path, &again).unwrap();
        assert_eq!(all.stopped_early, None);
        let full = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
        assert_eq!(all.messages, full.message_count);
    }
}
