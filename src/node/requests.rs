//! The node's own services: `~/reset`, `~/pause`, and `~/attach` and `~/detach` (inputs:
//! recorded as received, applied between steps); then the parameter services.

use super::{Io, Runner};
use crate::input::Input;
use crate::msgs::{AttachResponse, DetachResponse, SetBoolResponse, TriggerResponse};
use ros2_client::ParameterValue;

impl Runner {
    pub(super) fn serve(&mut self) {
        while let Ok(Some((id, _))) = self.reset_srv.receive_request() {
            self.session.reset();
            self.halted = None;
            self.publish_outputs(true);
            let message = format!("back to the rest shape at t = {:.6} s", self.session.time());
            self.info(&format!("reset: {message}"));
            let _ = self
                .reset_srv
                .send_response(id, TriggerResponse { success: true, message });
        }
        // Attach and detach requests are inputs: recorded as received, applied between steps.
        while let Ok(Some((id, req))) = self.attach_srv.receive_request() {
            self.record(Io::Attach, 0, &req.attachment);
            let resp = match self.session.apply(&Input::Attach(req.attachment.clone())) {
                Ok(crate::session::Applied::Attached { vertices }) => {
                    let message = format!(
                        "'{}' holds {vertices} vertices to '{}'",
                        req.attachment.name, req.attachment.frame
                    );
                    self.info(&format!("attach: {message}"));
                    AttachResponse {
                        success: true,
                        message,
                        vertices: vertices as u32,
                    }
                }
                Ok(_) => unreachable!("an attach request attaches or is refused"),
                Err(e) => {
                    self.reject("attach", e.to_string());
                    AttachResponse {
                        success: false,
                        message: e.to_string(),
                        vertices: 0,
                    }
                }
            };
            let _ = self.attach_srv.send_response(id, resp);
        }
        while let Ok(Some((id, req))) = self.detach_srv.receive_request() {
            let name = crate::msgs::StringMsg { data: req.name.clone() };
            self.record(Io::Detach, 0, &name);
            let resp = match self.session.apply(&Input::Detach(name)) {
                Ok(crate::session::Applied::Detached { count }) => {
                    let message = format!("{count} attachment(s) freed");
                    self.info(&format!("detach: {message}"));
                    DetachResponse { success: true, message }
                }
                Ok(_) => unreachable!("a detach request detaches or is refused"),
                Err(e) => {
                    self.reject("detach", e.to_string());
                    DetachResponse {
                        success: false,
                        message: e.to_string(),
                    }
                }
            };
            let _ = self.detach_srv.send_response(id, resp);
        }
        while let Ok(Some((id, req))) = self.pause_srv.receive_request() {
            let r = self.set_parameters(&[("paused".to_string(), ParameterValue::Boolean(req.data))]);
            let resp = match r {
                Ok(()) => SetBoolResponse {
                    success: true,
                    message: if req.data { "paused" } else { "running" }.into(),
                },
                Err(reason) => SetBoolResponse {
                    success: false,
                    message: reason,
                },
            };
            let _ = self.pause_srv.send_response(id, resp);
        }
        self.serve_parameters();
    }
}
