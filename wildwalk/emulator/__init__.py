"""A stand-in for a real OP3: the simulated robot behind the ROS interface of ROBOTIS's op3_manager and usb_cam."""
