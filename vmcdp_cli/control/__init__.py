"""The scenario and the controller that plans on it, one step at a time: what a user puts in their own loop."""
