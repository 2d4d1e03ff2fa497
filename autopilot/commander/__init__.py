"""The commander: flight modes, arming, failsafes, auto-disarm and the landed state."""
