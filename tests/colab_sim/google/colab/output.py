"""``google.colab.output``: the lessons only switch on the custom widget manager."""

custom_widget_manager_enabled = False


def enable_custom_widget_manager() -> None:
    global custom_widget_manager_enabled
    custom_widget_manager_enabled = True
