// libFuzzer: a UDP datagram as the SSL rig receives it from the network, read
// as an SSL_WrapperPacket (vision) and as a grSim_Packet (what the simulated
// world reads), into keepout's structs and into keepout ssl decode's JSON
#include <cstdint>
#include <string_view>

#include "keepout/ssl.h"
#include "keepout/ssl_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view datagram(reinterpret_cast<const char*>(data), size);
  try {
    (void)keepout::ssl::parse_vision(datagram);
  } catch (const keepout::ssl::ProtocolError&) {
  }
  try {
    (void)keepout::ssl::parse_grsim(datagram);
  } catch (const keepout::ssl::ProtocolError&) {
  }
  for (const char* message : {"SSL_WrapperPacket", "grSim_Packet"}) {
    try {
      (void)keepout::ssl::decode_fields(message, datagram).dump(-1, ' ', false,
                                                               nlohmann::ordered_json::error_handler_t::replace);
    } catch (const keepout::ssl::FieldError&) {
    }
  }
  return 0;
}
