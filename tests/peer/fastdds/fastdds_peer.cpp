// Interoperability test against eProsima Fast DDS, the DDS of ROS 2's default middleware
// (rmw_fastrtps_cpp), framed the way rmw_fastrtps_cpp frames it: ROS 2 type names, topics
// rt/<name>, services as rq/<service>Request and rr/<service>Reply, a request carrying the
// client's reply-reader GUID as its related sample identity and a reply matched by the
// related sample identity it carries back.
//
// usage: fastdds_peer <domain> <node fully qualified name> [--security DIR] [--expect-silence S]
// (the node already running, with gravity off and publish_rate 100; see tests/peer/fastdds_peer.sh).
// Exits 0 when every check passes; prints FAIL: and exits 1 else.
//
// --security DIR: runs under DDS Security from the SROS2 enclave directory DIR (identity_ca.cert.pem,
// cert.pem, key.pem, permissions_ca.cert.pem, governance.p7s, permissions.p7s), with the built-in
// plugins as rmw_fastrtps_cpp configures them.
// --expect-silence S: instead of the checks below, expects to get nothing from a secured node for
// S seconds: no mesh, no match of its endpoints, no reply to a set_parameters of publish_rate.
//
//   1. reads ~/mesh (304 vertices of the built-in beam) and /diagnostics (the node's status),
//   2. pushes the free end with an AppliedForce along +y and sees the mesh move that way,
//   3. calls set_parameters with 200 unknown names and gets all 200 refusals in one reply larger
//      than one RTPS fragment, then sets publish_rate and reads it back with get_parameters,
//   4. pauses, resumes and resets the node through its std_srvs services.

#include "ros2PubSubTypes.h"

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/common/WriteParams.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <string>
#include <thread>

using namespace eprosima::fastdds::dds;
namespace ductile = ductile_msgs::msg::dds_;
namespace rcl = rcl_interfaces::msg::dds_;
namespace rcl_srv = rcl_interfaces::srv::dds_;
namespace std_srv = std_srvs::srv::dds_;

// Ends at once: std::exit would run static destructors under the running DDS threads.
[[noreturn]] static void fail(const std::string& what) {
    std::fprintf(stderr, "FAIL: %s\n", what.c_str());
    std::fflush(stderr);
    std::fflush(stdout);
    std::_Exit(1);
}

// Polls `ready` every 5 ms until it returns true or `seconds` pass.
static void wait_for(const std::string& what, const std::function<bool()>& ready, double seconds = 30.0) {
    auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
        if (ready()) return;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    fail("timed out waiting for " + what);
}

class Peer {
public:
    Peer(int domain, std::string fqn, const std::string& security) : fqn_(std::move(fqn)) {
        DomainParticipantQos qos = PARTICIPANT_QOS_DEFAULT;
        if (!security.empty()) {
            auto& p = qos.properties().properties();
            auto file = [&](const char* name) { return "file://" + security + "/" + name; };
            p.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
            p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file("identity_ca.cert.pem"));
            p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file("cert.pem"));
            p.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file("key.pem"));
            p.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
            p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file("permissions_ca.cert.pem"));
            p.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file("governance.p7s"));
            p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file("permissions.p7s"));
            p.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
        }
        dp_ = DomainParticipantFactory::get_instance()->create_participant(domain, qos);
        if (!dp_) fail("no participant");
        pub_ = dp_->create_publisher(PUBLISHER_QOS_DEFAULT);
        sub_ = dp_->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
    }
    ~Peer() {
        dp_->delete_contained_entities();
        DomainParticipantFactory::get_instance()->delete_participant(dp_);
    }

    // Reliable, volatile, keep-last `depth`: the rmw default for topics and services.
    template <class Qos> static Qos rmw_default(Qos q, int depth) {
        q.reliability().kind = RELIABLE_RELIABILITY_QOS;
        q.durability().kind = VOLATILE_DURABILITY_QOS;
        q.history().kind = KEEP_LAST_HISTORY_QOS;
        q.history().depth = depth;
        return q;
    }
    template <class PubSub> DataWriter* writer(const std::string& name, int depth = 10) {
        return pub_->create_datawriter(topic<PubSub>(name), rmw_default(DATAWRITER_QOS_DEFAULT, depth));
    }
    template <class PubSub> DataReader* reader(const std::string& name, int depth = 10) {
        return sub_->create_datareader(topic<PubSub>(name), rmw_default(DATAREADER_QOS_DEFAULT, depth));
    }

    // The latest sample waiting on `r`, if any.
    template <class T> bool take_last(DataReader* r, T& out) {
        T m;
        SampleInfo info;
        bool got = false;
        while (r->take_next_sample(&m, &info) == ReturnCode_t::RETCODE_OK) {
            if (info.valid_data) {
                out = m;
                got = true;
            }
        }
        return got;
    }

    // Calls service `name` as rmw_fastrtps_cpp does and returns its reply.
    template <class ReqPubSub, class RespPubSub, class Req, class Resp>
    Resp call(const std::string& name, Req& request) {
        Endpoint& e = endpoint<ReqPubSub, RespPubSub>(name);
        eprosima::fastrtps::rtps::WriteParams params;
        params.related_sample_identity().writer_guid() = e.replies->guid();
        if (!e.requests->write(&request, params)) fail(name + ": the request was not written");
        auto sent = params.sample_identity().sequence_number();
        Resp reply;
        wait_for("the reply to " + name, [&] {
            Resp m;
            SampleInfo info;
            while (e.replies->take_next_sample(&m, &info) == ReturnCode_t::RETCODE_OK) {
                auto& related = info.related_sample_identity;
                if (info.valid_data && related.sequence_number() == sent &&
                    (related.writer_guid() == e.replies->guid() || related.writer_guid() == e.requests->guid())) {
                    reply = m;
                    return true;
                }
            }
            return false;
        }, 10.0);
        return reply;
    }

    // Writes a set_parameters request without waiting for the service to match; true when a reply
    // to it (or any reply) arrives within `seconds`.
    bool set_parameters_answered(rcl_srv::SetParameters_Request_& request, double seconds) {
        auto* requests = writer<rcl_srv::SetParameters_Request_PubSubType>("rq" + fqn_ + "/set_parametersRequest");
        auto* replies = reader<rcl_srv::SetParameters_Response_PubSubType>("rr" + fqn_ + "/set_parametersReply");
        eprosima::fastrtps::rtps::WriteParams params;
        params.related_sample_identity().writer_guid() = replies->guid();
        auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
        while (std::chrono::steady_clock::now() < end) {
            requests->write(&request, params);
            rcl_srv::SetParameters_Response_ m;
            SampleInfo info;
            while (replies->take_next_sample(&m, &info) == ReturnCode_t::RETCODE_OK)
                if (info.valid_data) return true;
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        return false;
    }

    const std::string fqn_;

private:
    struct Endpoint {
        DataWriter* requests;
        DataReader* replies;
    };

    template <class PubSub> Topic* topic(const std::string& name) {
        TypeSupport type(new PubSub());
        type.register_type(dp_);
        if (auto* found = dp_->find_topic(name, eprosima::fastrtps::Duration_t(0, 0))) return found;
        Topic* t = dp_->create_topic(name, type.get_type_name(), TOPIC_QOS_DEFAULT);
        if (!t) fail("topic " + name);
        return t;
    }

    template <class ReqPubSub, class RespPubSub> Endpoint& endpoint(const std::string& name) {
        auto it = services_.find(name);
        if (it != services_.end()) return it->second;
        Endpoint e{writer<ReqPubSub>("rq" + fqn_ + "/" + name + "Request"),
                   reader<RespPubSub>("rr" + fqn_ + "/" + name + "Reply")};
        wait_for("the node's " + name + " service", [&] {
            PublicationMatchedStatus p;
            SubscriptionMatchedStatus s;
            e.requests->get_publication_matched_status(p);
            e.replies->get_subscription_matched_status(s);
            return p.current_count > 0 && s.current_count > 0;
        });
        // The node's reply writer must also have matched our reply reader on its side.
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        return services_.emplace(name, e).first->second;
    }

    DomainParticipant* dp_;
    Publisher* pub_;
    Subscriber* sub_;
    std::map<std::string, Endpoint> services_;
};

static rcl::Parameter_ double_parameter(const std::string& name, double value) {
    rcl::Parameter_ p;
    p.name(name);
    p.value().type(3);  // PARAMETER_DOUBLE
    p.value().double_value(value);
    return p;
}

// Expects nothing from the node for `seconds`: no mesh, no matched endpoint, no reply (the node is
// secured and this peer is not let in).
static int expect_silence(Peer& peer, double seconds) {
    const std::string& fqn = peer.fqn_;
    auto* meshes = peer.reader<ductile::DeformedMesh_PubSubType>("rt" + fqn + "/mesh", 1);
    rcl_srv::SetParameters_Request_ rate;
    rate.parameters().push_back(double_parameter("publish_rate", 7.0));
    if (peer.set_parameters_answered(rate, seconds)) fail("a set_parameters reply reached a peer that should be shut out");
    ductile::DeformedMesh_ m;
    if (peer.take_last(meshes, m)) fail("a mesh reached a peer that should be shut out");
    SubscriptionMatchedStatus matched;
    meshes->get_subscription_matched_status(matched);
    if (matched.total_count != 0) fail("the node's mesh writer matched a peer that should be shut out");
    std::printf("fastdds peer: shut out as expected: no mesh, no match, no reply to set_parameters in %.0f s\n", seconds);
    return 0;
}

int main(int argc, char** argv) {
    const char* usage = "usage: fastdds_peer <domain> <node fully qualified name> [--security DIR] [--expect-silence S]";
    if (argc < 3) fail(usage);
    std::string security;
    double silence = 0.0;
    for (int i = 3; i < argc; i += 2) {
        std::string flag = argv[i];
        if (i + 1 >= argc) fail(usage);
        if (flag == "--security") security = argv[i + 1];
        else if (flag == "--expect-silence") silence = std::atof(argv[i + 1]);
        else fail(usage);
    }
    Peer peer(std::atoi(argv[1]), argv[2], security);
    if (silence > 0.0) return expect_silence(peer, silence);
    const std::string& fqn = peer.fqn_;

    // 1. The mesh and the node's status.
    auto* meshes = peer.reader<ductile::DeformedMesh_PubSubType>("rt" + fqn + "/mesh", 1);
    auto* diags = peer.reader<diagnostic_msgs::msg::dds_::DiagnosticArray_PubSubType>("rt/diagnostics");
    ductile::DeformedMesh_ rest;
    wait_for("a first mesh", [&] { return peer.take_last(meshes, rest); });
    if (rest.positions().size() != 3 * 304 || rest.tets().size() != 4 * 972)
        fail("mesh layout: " + std::to_string(rest.positions().size() / 3) + " vertices");
    if (rest.header().frame_id() != "world") fail("mesh frame " + rest.header().frame_id());
    wait_for("the node's status on /diagnostics", [&] {
        diagnostic_msgs::msg::dds_::DiagnosticArray_ d;
        if (!peer.take_last(diags, d)) return false;
        for (auto& s : d.status())
            if (s.hardware_id() == fqn) return true;
        return false;
    });

    // 2. A push on the free end (vertex 300 of the beam) along +y.
    auto* forces = peer.writer<ductile::AppliedForce_PubSubType>("rt" + fqn + "/applied_force", 100);
    wait_for("the node's force subscription", [&] {
        PublicationMatchedStatus p;
        forces->get_publication_matched_status(p);
        return p.current_count > 0;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    ductile::AppliedForce_ push;
    push.header().frame_id("world");
    push.id(7);
    push.vertex(300);
    push.force().y(0.5);
    if (!forces->write(&push)) fail("the force was not written");
    const float y0 = rest.positions()[3 * 300 + 1];
    double moved = 0.0;
    wait_for("the free end pushed along +y", [&] {
        ductile::DeformedMesh_ m;
        if (!peer.take_last(meshes, m) || m.positions().size() != rest.positions().size()) return false;
        moved = m.positions()[3 * 300 + 1] - y0;
        return moved > 1e-4;
    });

    // 3. Parameters: publish_rate still as the node started (no shut-out peer set it), a reply of
    // 200 results (larger than one fragment), then a set and a get.
    rcl_srv::GetParameters_Request_ initial;
    initial.names({"publish_rate"});
    auto started = peer.call<rcl_srv::GetParameters_Request_PubSubType, rcl_srv::GetParameters_Response_PubSubType,
                             rcl_srv::GetParameters_Request_, rcl_srv::GetParameters_Response_>("get_parameters", initial);
    if (started.values().size() != 1 || started.values()[0].double_value() != 100.0)
        fail("publish_rate is not the 100 Hz the node started with");
    rcl_srv::SetParameters_Request_ unknown;
    for (int i = 0; i < 200; ++i)
        unknown.parameters().push_back(double_parameter("no_such_parameter_" + std::to_string(i), 1.0));
    auto refused = peer.call<rcl_srv::SetParameters_Request_PubSubType, rcl_srv::SetParameters_Response_PubSubType,
                             rcl_srv::SetParameters_Request_, rcl_srv::SetParameters_Response_>("set_parameters", unknown);
    if (refused.results().size() != 200) fail("set_parameters of 200: " + std::to_string(refused.results().size()) + " results");
    for (int i = 0; i < 200; ++i) {
        auto& r = refused.results()[i];
        if (r.successful() || r.reason().find("no_such_parameter_" + std::to_string(i)) == std::string::npos)
            fail("set_parameters result " + std::to_string(i) + ": " + r.reason());
    }
    rcl_srv::SetParameters_Request_ rate;
    rate.parameters().push_back(double_parameter("publish_rate", 50.0));
    auto set = peer.call<rcl_srv::SetParameters_Request_PubSubType, rcl_srv::SetParameters_Response_PubSubType,
                         rcl_srv::SetParameters_Request_, rcl_srv::SetParameters_Response_>("set_parameters", rate);
    if (set.results().size() != 1 || !set.results()[0].successful()) fail("set publish_rate");
    rcl_srv::GetParameters_Request_ get;
    get.names({"publish_rate", "material.youngs_modulus"});
    auto got = peer.call<rcl_srv::GetParameters_Request_PubSubType, rcl_srv::GetParameters_Response_PubSubType,
                         rcl_srv::GetParameters_Request_, rcl_srv::GetParameters_Response_>("get_parameters", get);
    if (got.values().size() != 2 || got.values()[0].double_value() != 50.0 || got.values()[1].double_value() != 1.0e6)
        fail("get_parameters");

    // 4. Pause, resume, reset.
    for (bool paused : {true, false}) {
        std_srv::SetBool_Request_ req;
        req.data(paused);
        auto r = peer.call<std_srv::SetBool_Request_PubSubType, std_srv::SetBool_Response_PubSubType,
                           std_srv::SetBool_Request_, std_srv::SetBool_Response_>("pause", req);
        if (!r.success() || r.message() != (paused ? "paused" : "running")) fail("pause: " + r.message());
    }
    std_srv::Trigger_Request_ trigger;
    auto reset = peer.call<std_srv::Trigger_Request_PubSubType, std_srv::Trigger_Response_PubSubType,
                           std_srv::Trigger_Request_, std_srv::Trigger_Response_>("reset", trigger);
    if (!reset.success() || reset.message().rfind("back to the rest shape", 0) != 0) fail("reset: " + reset.message());

    std::printf("fastdds peer: mesh of 304 vertices, tip pushed %.3f mm along +y; set_parameters reply of 200 results; "
                "get_parameters, pause, resume, reset answered\n", moved * 1e3);
    std::printf("fastdds peer: all checks passed\n");
    return 0;
}
