//! The six standard parameter services, served by the node itself so that descriptions,
//! ranges and read-only flags are those of the parameter table, and a change is applied
//! between steps (all of a request, or none with the reason).

use super::service::Service as Server;
use super::{Runner, Settings};
use crate::config::{self, Kind, PARAMS, Value, spec_of};
use ros2_client::ParameterValue;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
use std::time::Instant;

pub(super) struct ParameterServers {
    pub(super) get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    pub(super) get_types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    pub(super) set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    pub(super) set_atomically: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    pub(super) list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    pub(super) describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
}

pub(super) fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Int(i) => ParameterValue::Integer(*i),
        Value::Double(d) => ParameterValue::Double(*d),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::IntArray(a) => ParameterValue::IntegerArray(a.clone()),
        Value::DoubleArray(a) => ParameterValue::DoubleArray(a.clone()),
        Value::StringArray(a) => ParameterValue::StringArray(a.clone()),
    }
}

fn from_ros(name: &str, v: &ParameterValue) -> Result<Value, String> {
    Ok(match v {
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::Int(*i),
        ParameterValue::Double(d) => Value::Double(*d),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::IntegerArray(a) => Value::IntArray(a.clone()),
        ParameterValue::DoubleArray(a) => Value::DoubleArray(a.clone()),
        ParameterValue::StringArray(a) => Value::StringArray(a.clone()),
        other => {
            return Err(format!(
                "parameter '{name}': value {other:?} has a type no parameter of this node has"
            ));
        }
    })
}

fn ros_type_code(kind: Kind) -> u8 {
    match kind {
        Kind::Bool => raw::ParameterType::BOOL,
        Kind::Int => raw::ParameterType::INTEGER,
        Kind::Double => raw::ParameterType::DOUBLE,
        Kind::String => raw::ParameterType::STRING,
        Kind::IntArray => raw::ParameterType::INTEGER_ARRAY,
        Kind::DoubleArray => raw::ParameterType::DOUBLE_ARRAY,
        Kind::StringArray => raw::ParameterType::STRING_ARRAY,
    }
}

impl Runner {
    /// Answers the parameter requests waiting.
    pub(super) fn serve_parameters(&mut self) {
        while let Ok(Some((id, req))) = self.param_srv.get.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| raw::ParameterValue::from(self.value_of(n)))
                .collect();
            let _ = self
                .param_srv
                .get
                .send_response(id, rcl::GetParametersResponse { values });
        }
        while let Ok(Some((id, req))) = self.param_srv.get_types.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| ParameterValue::to_parameter_type_raw(&self.value_of(n)))
                .collect();
            let _ = self
                .param_srv
                .get_types
                .send_response(id, rcl::GetParameterTypesResponse { values });
        }
        while let Ok(Some((id, req))) = self.param_srv.set.receive_request() {
            let results = req
                .parameter
                .into_iter()
                .map(|p| {
                    let p = ros2_client::Parameter::from(p);
                    raw::SetParametersResult::from(self.set_parameters(&[(p.name, p.value)]))
                })
                .collect();
            let _ = self
                .param_srv
                .set
                .send_response(id, rcl::SetParametersResponse { results });
        }
        while let Ok(Some((id, req))) = self.param_srv.set_atomically.receive_request() {
            let changes: Vec<(String, ParameterValue)> = req
                .parameter
                .into_iter()
                .map(|p| {
                    let p = ros2_client::Parameter::from(p);
                    (p.name, p.value)
                })
                .collect();
            let result = raw::SetParametersResult::from(self.set_parameters(&changes));
            let _ = self
                .param_srv
                .set_atomically
                .send_response(id, rcl::SetParametersAtomicallyResponse { result });
        }
        while let Ok(Some((id, req))) = self.param_srv.list.receive_request() {
            let result = list_parameters(&self.params, &req.prefixes, req.depth);
            let _ = self
                .param_srv
                .list
                .send_response(id, rcl::ListParametersResponse { result });
        }
        while let Ok(Some((id, req))) = self.param_srv.describe.receive_request() {
            let values = req.names.iter().map(|n| describe(n)).collect();
            let _ = self
                .param_srv
                .describe
                .send_response(id, rcl::DescribeParametersResponse { values });
        }
    }

    fn value_of(&self, name: &str) -> ParameterValue {
        self.params.get(name).map(to_ros).unwrap_or(ParameterValue::NotSet)
    }

    /// Applies parameter changes all together, or none with the reason.
    pub(super) fn set_parameters(&mut self, changes: &[(String, ParameterValue)]) -> Result<(), String> {
        let r = self.try_set_parameters(changes);
        if let Err(reason) = &r {
            self.reject("parameters", reason.clone());
        }
        r
    }

    fn try_set_parameters(&mut self, changes: &[(String, ParameterValue)]) -> Result<(), String> {
        let mut p = self.params.clone();
        for (name, value) in changes {
            let spec = spec_of(name).map_err(|e| e.to_string())?;
            let v = from_ros(name, value)?;
            p.set_value(name, v).map_err(|e| e.to_string())?;
            if !spec.runtime && p.get(name) != self.params.get(name) {
                return Err(format!(
                    "'{name}' cannot change while the node runs; restart it with -p {name}:=<value> or a parameter file"
                ));
            }
        }
        let sim = config::sim_params(&p).map_err(|e| e.to_string())?;
        let objects = config::object_params(&p).map_err(|e| e.to_string())?;
        let settings = Settings::from(&p).map_err(|e| e.to_string())?;
        super::wall_clock_pace(self.session.frames().mode, settings.real_time_factor)?;
        self.session.sim_mut().set_params(sim).map_err(|e| e.to_string())?;
        if !objects.is_empty() {
            // Checked with the scene's new parameters by object_params: this cannot fail.
            self.session
                .sim_mut()
                .set_object_params(&objects)
                .map_err(|e| e.to_string())?;
        }
        self.session.max_force = p.f64("input.max_force").map_err(|e| e.to_string())?;
        let (wait, lag) = (p.f64("tf.wait"), p.f64("tf.max_lag"));
        self.session
            .set_tf_timing(wait.map_err(|e| e.to_string())?, lag.map_err(|e| e.to_string())?);
        if settings.real_time_factor != self.settings.real_time_factor || settings.paused != self.settings.paused {
            self.anchor = (Instant::now(), self.session.time());
        }
        if settings.publish_rate != self.settings.publish_rate {
            self.session.set_publish_rate(settings.publish_rate);
        }
        if !settings.paused && self.halted.is_some() {
            // Resuming after a failed step: try again (e.g. with a smaller time step).
            self.halted = None;
        }
        self.settings = settings;
        for limit in &mut self.input_limits {
            limit.set_rate(self.settings.max_input_rate);
        }
        for (name, _) in changes {
            let v = to_ros(p.get(name).expect("just set"));
            if let Err(e) = self.node.set_parameter(name, v) {
                tracing::debug!("parameter mirror {name}: {e}");
            }
        }
        self.params = p;
        self.info(&format!(
            "parameters set: {}",
            changes.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
        ));
        Ok(())
    }
}

/// `list_parameters` with rclcpp's semantics (prefixes, depth; 0 = unlimited): every declared
/// parameter, and the objects' own keys that `params` sets.
fn list_parameters(params: &config::Params, prefixes: &[String], depth: u64) -> rcl::ListParametersResult {
    let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
    let mut result = rcl::ListParametersResult {
        names: vec![],
        prefixes: vec![],
    };
    let own = params
        .iter()
        .map(|(k, _)| k)
        .filter(|k| config::object_key(k).is_some());
    let names = PARAMS.iter().map(|s| s.name).chain(own);
    for name in names {
        let all = prefixes.is_empty() && within(name);
        let matched = prefixes.iter().any(|prefix| {
            name == prefix
                || name
                    .strip_prefix(prefix.as_str())
                    .and_then(|rest| rest.strip_prefix('.'))
                    .is_some_and(|rest| within(&format!(".{rest}")))
        });
        if all || matched {
            result.names.push(name.to_string());
            if let Some((ns, _)) = name.rsplit_once('.')
                && !result.prefixes.iter().any(|p| p == ns)
            {
                result.prefixes.push(ns.to_string());
            }
        }
    }
    result
}

/// The descriptor of a parameter: description with unit, range, constraints, read-only flag.
fn describe(name: &str) -> raw::ParameterDescriptor {
    let empty = |name: &str, ty: u8, description: &str, read_only: bool| raw::ParameterDescriptor {
        name: name.into(),
        r#type: ty,
        description: description.into(),
        additional_constraints: String::new(),
        read_only,
        dynamic_typing: false,
        floating_point_range: vec![],
        integer_range: vec![],
    };
    let Ok(spec) = spec_of(name) else {
        return empty(name, raw::ParameterType::NOT_SET, "unknown parameter", true);
    };
    let mut d = empty(name, ros_type_code(spec.kind()), &spec.described(), !spec.runtime);
    let mut constraints = Vec::new();
    if let Some((lo, hi)) = spec.range {
        match spec.kind() {
            Kind::Int | Kind::IntArray => d.integer_range.push(raw::IntegerRange {
                from_value: lo as i64,
                to_value: hi as i64,
                step: 0,
            }),
            // A descriptor holds one range: 0 … hi, and the gap below lo said in words.
            _ => d.floating_point_range.push(raw::FloatingPointRange {
                from_value: if spec.or_zero { 0.0 } else { lo },
                to_value: hi,
                step: 0.0,
            }),
        }
        if spec.or_zero {
            constraints.push(format!("0, or at least {}", crate::config::number_text(lo)));
        }
    }
    if let Some(n) = spec.len {
        constraints.push(format!("exactly {n} elements"));
    }
    if !spec.choices.is_empty() {
        constraints.push(format!("one of: {}", spec.choices.join(", ")));
    }
    if !spec.runtime {
        constraints.push("fixed while the node runs: set it in the parameter file or with -p".into());
    } else {
        constraints.push("takes effect between two steps".into());
    }
    d.additional_constraints = constraints.join("; ");
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_listed_and_described() {
        let defaults = config::Params::defaults();
        let all = list_parameters(&defaults, &[], 0);
        assert_eq!(
            all.names.len(),
            PARAMS.len(),
            "every declared parameter once (use_sim_time among them)"
        );
        // rclcpp counts the separator after the prefix: depth 2 = the prefix's direct children.
        let solver = list_parameters(&defaults, &["solver".into()], 2);
        assert!(
            solver.names.iter().all(|n| n.starts_with("solver.")),
            "{:?}",
            solver.names
        );
        assert!(solver.names.contains(&"solver.time_step".to_string()));
        let d = describe("material.poisson_ratio");
        assert!(!d.read_only && d.floating_point_range.len() == 1);
        assert!(describe("mesh.file").read_only);
        assert_eq!(describe("nonexistent").r#type, raw::ParameterType::NOT_SET);
    }
}
