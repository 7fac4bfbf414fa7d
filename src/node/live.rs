//! The live view without ROS: a Foxglove WebSocket server in the node (parameter
//! `foxglove_port`, 0 = off) that advertises the node's topics under their ROS names with their
//! `ros2msg` schemas and `cdr` encoding, and sends each message as it is published. The Foxglove
//! app connects to `ws://ADDRESS:PORT` and decodes them as it decodes a ROS 2 bag.
//!
//! Memory is bounded whatever the clients do: at most [`MAX_CLIENTS`] are connected (more are
//! closed at once, and counted), and each has a queue of at most [`BACKLOG`] messages and
//! [`BACKLOG_BYTES`] that drops its oldest messages to make room (counted), so a slow, stalled
//! or vanished client never holds up the simulation nor grows the node. The bound is
//! `MAX_CLIENTS × (BACKLOG_BYTES + 2 × the largest message)`: the queue, the message being
//! written and the socket's write buffer.

use crate::msgdef::full_definition;
use std::sync::Arc;

/// Messages queued per client before the oldest is dropped.
const BACKLOG: usize = 256;
/// Bytes queued per client before the oldest messages are dropped (a message larger than
/// this alone is queued alone).
pub const BACKLOG_BYTES: usize = 4 << 20;
/// Clients connected at once (the Foxglove app opens one connection per window).
pub const MAX_CLIENTS: usize = 8;

/// What `/diagnostics` says of the live view.
pub(super) struct LiveFigures {
    pub(super) clients: usize,
    /// Connections closed at once because [`MAX_CLIENTS`] were connected, since the start.
    pub(super) refused: u64,
    /// Messages dropped for clients that did not keep up, since the start.
    pub(super) dropped: u64,
}

pub(super) struct LiveView {
    /// The channels' context, alive as long as they are.
    _context: Arc<foxglove::Context>,
    handle: Option<foxglove::WebSocketServerHandle>,
    /// The channel of each of the node's topics served, by index.
    channels: Vec<Option<Arc<foxglove::RawChannel>>>,
}

impl LiveView {
    /// Serves the node's topics, each `(type, fully qualified name)` or `None` (not served), on
    /// `address:port`.
    pub(super) fn start(
        address: &str,
        port: u16,
        node: &str,
        topics: &[Option<(&str, String)>],
    ) -> anyhow::Result<Self> {
        let ctx = foxglove::Context::new();
        let mut channels = vec![None; topics.len()];
        for (index, (type_name, name)) in topics.iter().enumerate().filter_map(|(i, t)| Some((i, t.as_ref()?))) {
            let definition = full_definition(type_name).map_err(|e| anyhow::anyhow!("{e}"))?;
            let channel = foxglove::ChannelBuilder::new(name.as_str())
                .schema(foxglove::Schema::new(*type_name, "ros2msg", definition.into_bytes()))
                .message_encoding("cdr")
                .context(&ctx)
                .build_raw()
                .map_err(|e| anyhow::anyhow!("live view channel {name}: {e}"))?;
            channels[index] = Some(channel);
        }
        let handle = foxglove::WebSocketServer::new()
            .name(node)
            .bind(address, port)
            .message_backlog_size(BACKLOG)
            .message_backlog_bytes(BACKLOG_BYTES)
            .max_clients(MAX_CLIENTS)
            .context(&ctx)
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("live view (Foxglove WebSocket) on {address}:{port}: {e}"))?;
        Ok(LiveView {
            _context: ctx,
            handle: Some(handle),
            channels,
        })
    }

    /// The port the server listens on.
    pub(super) fn port(&self) -> u16 {
        self.handle.as_ref().map_or(0, |h| h.port())
    }

    pub(super) fn figures(&self) -> LiveFigures {
        let h = self.handle.as_ref();
        LiveFigures {
            clients: h.map_or(0, |h| h.client_count()),
            refused: h.map_or(0, |h| h.refused_clients()),
            dropped: h.map_or(0, |h| h.dropped_messages()),
        }
    }

    /// Whether a client subscribed to the channel of topic `index`.
    pub(super) fn wants(&self, index: usize) -> bool {
        matches!(self.channels.get(index), Some(Some(c)) if c.has_sinks())
    }

    /// Sends the CDR bytes of a message on topic `index`'s channel, stamped `time_ns`
    /// (simulation time).
    pub(super) fn log(&self, index: usize, cdr: &[u8], time_ns: u64) {
        if let Some(Some(channel)) = self.channels.get(index) {
            channel.log_with_meta(
                cdr,
                foxglove::PartialMetadata {
                    log_time: Some(time_ns),
                },
            );
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        for c in self.channels.iter().flatten() {
            c.close();
        }
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}
