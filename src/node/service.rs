//! A service in both request layouts of ROS 2's DDS middlewares, on the same topics
//! (`rq/<service>Request`, `rr/<service>Reply`): rmw_fastrtps (and RustDDS-based clients) carry
//! the request id as the related sample identity (inline QoS) and the request alone in the
//! payload; rmw_cyclonedds puts a 16-byte header (`uint64 client guid; int64 sequence number`)
//! before the request and expects it back before the reply. Each request is answered in its
//! client's layout, told by the vendor id that starts the requesting writer's GUID.

use ros2_client::{Message, Node, RmwRequestId, Server, ServiceMapping, ServiceTypeName};

/// The vendor id of Eclipse Cyclone DDS, the first two bytes of its GUID prefixes.
const ECLIPSE: [u8; 2] = [0x01, 0x10];

/// Most samples one call takes from one server (a bound on a flood of foreign requests).
const MAX_TAKEN: usize = 1000;

/// Whether a request came from a Cyclone DDS writer.
fn from_cyclone(id: &RmwRequestId) -> bool {
    id.writer_gid.to_bytes16()[..2] == ECLIPSE
}

/// Two servers on one service: every request reaches both; each takes those of its layout.
pub(super) struct Service<Req: Message, Resp: Message> {
    plain: Server<Req, Resp>,
    cyclone: Server<Req, Resp>,
}

impl<Req: Message + Clone + 'static, Resp: Message + 'static> Service<Req, Resp> {
    pub(super) fn new(
        node: &mut Node,
        name: &ros2_client::Name,
        ty: &ServiceTypeName,
        qos: ros2_client::QosProfile,
    ) -> anyhow::Result<Self> {
        let mut server = |mapping| {
            node.create_server(mapping, name, ty, qos.clone(), qos.clone())
                .map_err(|e| anyhow::anyhow!("service {name:?}: {e:?}"))
        };
        Ok(Service {
            plain: server(ServiceMapping::Enhanced)?,
            cyclone: server(ServiceMapping::Cyclone)?,
        })
    }

    /// The next request waiting, in either layout. A request that does not decode in the
    /// layout of its writer is dropped (as a server of one layout would).
    pub(super) fn receive_request(&self) -> Result<Option<(RmwRequestId, Req)>, std::convert::Infallible> {
        for (server, cyclone) in [(&self.plain, false), (&self.cyclone, true)] {
            for _ in 0..MAX_TAKEN {
                match server.receive_request() {
                    Ok(Some((id, req))) if from_cyclone(&id) == cyclone => return Ok(Some((id, req))),
                    // The other server's request, read in the wrong layout, or one that does not decode.
                    Ok(Some(_)) | Err(_) => continue,
                    Ok(None) => break,
                }
            }
        }
        Ok(None)
    }

    /// Sends the response in the layout of the request's client.
    pub(super) fn send_response(&self, id: RmwRequestId, resp: Resp) -> ros2_client::WriteResult<(), ()> {
        if from_cyclone(&id) {
            self.cyclone.send_response(id, resp)
        } else {
            self.plain.send_response(id, resp)
        }
    }
}
