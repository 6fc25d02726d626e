# skincap_net: the wire format codec (pure, on core) and its Boost.Asio transport. Filled in by the
# net issue; nothing is built here yet.
