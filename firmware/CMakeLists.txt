# skincapd, the daemon on the box. Filled in by the appliance issue; nothing is built here yet.
