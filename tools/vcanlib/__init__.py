"""What tools/vcan is made of: a vcan0 on this kernel (host_vcan), else a user-mode Linux guest
whose kernel comes from Debian's packages (debian_uml) and that runs one command (uml_guest,
guest-init, guest_sys); no-mf4 keeps asammdf out of the guest's Python."""
