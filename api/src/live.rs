//! `GET /api/live`: a WebSocket that sends a [`LiveFrame`] every [`FRAME_INTERVAL`] — the
//! latest status (the latest-value slot: a slow client only skips frames) and the history
//! samples since its previous frame. Nothing it does reaches the control loop.

use crate::publish::Feed;
use crate::status::LiveFrame;
use axum::extract::ws::{Message, WebSocket};
use std::time::Duration;
use tokio::time::MissedTickBehavior;

/// Time between frames: 30 Hz.
pub const FRAME_INTERVAL: Duration = Duration::from_millis(33);
/// The most samples in one frame (1 s at 100 Hz): a client that fell behind gets the newest.
pub const MAX_SAMPLES_PER_FRAME: usize = 100;

/// Serves one client until it closes, its socket fails, or the loop stops publishing.
pub async fn run(mut socket: WebSocket, feed: Feed) {
    let mut last_t_s = feed.latest().status.sample.t_s;
    let mut frames = tokio::time::interval(FRAME_INTERVAL);
    frames.set_missed_tick_behavior(MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = frames.tick() => {}
            msg = socket.recv() => match msg {
                Some(Ok(Message::Close(_))) | Some(Err(_)) | None => return,
                Some(Ok(_)) => continue,
            },
        }
        if feed.is_closed() {
            // The loop ended: its publisher is gone.
            let _ = socket.send(Message::Close(None)).await;
            return;
        }
        let snapshot = feed.latest();
        let samples = feed.history.since(last_t_s, MAX_SAMPLES_PER_FRAME);
        if let Some(s) = samples.last() {
            last_t_s = s.t_s;
        }
        let frame = LiveFrame {
            kind: "snapshot".into(),
            status: snapshot.status.clone(),
            samples,
        };
        let Ok(text) = serde_json::to_string(&frame) else {
            return;
        };
        if socket.send(Message::Text(text.into())).await.is_err() {
            return;
        }
    }
}
