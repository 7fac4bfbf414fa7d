//! The live view without ROS: a Foxglove WebSocket server in the node (parameter
//! `foxglove_port`, 0 = off) that advertises the node's topics under their ROS names with their
//! `ros2msg` schemas and `cdr` encoding, and sends each message as it is published. The Foxglove
//! app connects to `ws://ADDRESS:PORT` and decodes them as it decodes a ROS 2 bag. Each client
//! has a bounded queue (`BACKLOG` messages) that drops its oldest message when full, so a slow or
//! vanished client never holds up the simulation.

use crate::msgdef::full_definition;
use std::sync::Arc;

/// Messages queued per client before the oldest is dropped.
const BACKLOG: usize = 256;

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
